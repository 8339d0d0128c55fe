//! A record's length fields checked against the record itself before the
//! `mcap` crate parses it: its parser reserves a string's claimed length
//! (up to 4 GiB, from a u32) before it finds the record too short, so a
//! damaged length would be an allocation of that size.

use mcap::records::op;

/// Whether every string and map a record of `opcode` (one the readers
/// parse: schema, channel, metadata) claims fits in its `data`.
pub(crate) fn lengths_fit(opcode: u8, data: &[u8]) -> Result<(), String> {
    let mut f = Fields { data, at: 0 };
    let fit = match opcode {
        // Id, name, encoding (the data's own length the parser checks).
        op::SCHEMA => f
            .skip(2)
            .and_then(|()| f.string())
            .and_then(|()| f.string()),
        // Id, schema id, topic, message encoding, metadata.
        op::CHANNEL => f
            .skip(4)
            .and_then(|()| f.string())
            .and_then(|()| f.string())
            .and_then(|()| f.map()),
        op::METADATA => f.string().and_then(|()| f.map()),
        _ => Some(()),
    };
    fit.ok_or_else(|| {
        format!(
            "a record (opcode {opcode:#04x}) of {} bytes whose fields claim more",
            data.len()
        )
    })
}

/// A record's bytes, walked field by field.
struct Fields<'a> {
    data: &'a [u8],
    at: usize,
}

impl Fields<'_> {
    fn skip(&mut self, n: usize) -> Option<()> {
        let end = self.at.checked_add(n)?;
        (end <= self.data.len()).then(|| self.at = end)
    }

    fn u32(&mut self) -> Option<usize> {
        let b = self.data.get(self.at..self.at.checked_add(4)?)?;
        self.at += 4;
        Some(u32::from_le_bytes(b.try_into().ok()?) as usize)
    }

    /// A u32 length and that many bytes.
    fn string(&mut self) -> Option<()> {
        let n = self.u32()?;
        self.skip(n)
    }

    /// A u32 length in bytes, and strings (key, value) filling it.
    fn map(&mut self) -> Option<()> {
        let n = self.u32()?;
        let end = self.at.checked_add(n)?;
        if end > self.data.len() {
            return None;
        }
        while self.at < end {
            self.string()?;
            self.string()?;
        }
        (self.at == end).then_some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &[u8]) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s);
        v
    }

    /// A channel record: ids, topic, encoding, a one-entry map.
    fn channel(topic_len: Option<u32>) -> Vec<u8> {
        let mut r = vec![1, 0, 2, 0];
        let mut topic = string(b"/flexloop/state");
        if let Some(n) = topic_len {
            topic[..4].copy_from_slice(&n.to_le_bytes());
        }
        r.extend(topic);
        r.extend(string(b"protobuf"));
        let entry = [string(b"k"), string(b"v")].concat();
        r.extend((entry.len() as u32).to_le_bytes());
        r.extend(entry);
        r
    }

    #[test]
    fn a_length_longer_than_its_record_is_found_before_parsing() {
        let good = channel(None);
        assert_eq!(lengths_fit(op::CHANNEL, &good), Ok(()));
        assert!(mcap::parse_record(op::CHANNEL, &good).is_ok());
        for n in [u32::MAX, 1 << 31, 16] {
            let bad = channel(Some(n));
            assert!(lengths_fit(op::CHANNEL, &bad).is_err(), "{n}");
        }
        // A map that claims more than is left, or ends inside an entry.
        let mut bad = good.clone();
        let at = bad.len() - 10 - 4;
        bad[at..at + 4].copy_from_slice(&100u32.to_le_bytes());
        assert!(lengths_fit(op::CHANNEL, &bad).is_err());
        bad[at..at + 4].copy_from_slice(&7u32.to_le_bytes());
        assert!(lengths_fit(op::CHANNEL, &bad).is_err());
        assert!(lengths_fit(op::METADATA, &[0xff, 0xff, 0xff, 0xff]).is_err());
        assert!(lengths_fit(op::SCHEMA, &[1]).is_err());
    }
}
