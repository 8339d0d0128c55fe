//! Bad settings are refused with one clear line, before anything is served.

use std::net::TcpListener;

use flexloop_live::{LiveError, LiveOptions, LiveView};

fn options(max_rate_hz: f64) -> LiveOptions {
    LiveOptions {
        max_rate_hz,
        ..LiveOptions::default()
    }
}

fn one_line(e: &LiveError) -> String {
    let text = e.to_string();
    assert!(!text.contains('\n'), "{text:?}");
    assert!(text.starts_with("live view: "), "{text:?}");
    text
}

#[test]
fn a_rate_that_is_not_finite_and_positive_is_refused() {
    for bad in [0.0, -50.0, f64::NAN, f64::INFINITY] {
        let e = LiveView::start("127.0.0.1:0".parse().unwrap(), options(bad)).unwrap_err();
        assert!(matches!(e, LiveError::BadRate(_)), "{e:?}");
        one_line(&e);
    }
}

#[test]
fn an_address_in_use_is_refused() {
    let taken = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap();
    let e = LiveView::start(addr, LiveOptions::default()).unwrap_err();
    assert!(matches!(e, LiveError::Bind { .. }), "{e:?}");
    assert!(one_line(&e).contains(&addr.to_string()));
}

#[test]
fn ipv6_loopback_is_served() {
    // Skipped where the machine has no IPv6 loopback (some containers).
    if TcpListener::bind("[::1]:0").is_err() {
        return;
    }
    let live = LiveView::start("[::1]:0".parse().unwrap(), LiveOptions::default()).unwrap();
    assert!(live.local_addr().is_ipv6());
    assert_ne!(live.local_addr().port(), 0);
    live.stop();
}

#[test]
fn a_duplicate_topic_and_a_schema_that_is_not_json_are_refused() {
    let live = LiveView::start("127.0.0.1:0".parse().unwrap(), LiveOptions::default()).unwrap();
    live.channel("/state", "flexloop.State", r#"{"type":"object"}"#)
        .unwrap();
    let e = live
        .channel_unthinned("/state", "flexloop.State", r#"{"type":"object"}"#)
        .unwrap_err();
    assert!(
        matches!(e, LiveError::DuplicateTopic(ref t) if t == "/state"),
        "{e:?}"
    );
    one_line(&e);

    let e = live
        .channel("/torque", "flexloop.Torque", "{not json")
        .unwrap_err();
    assert!(matches!(e, LiveError::BadSchema { ref topic, .. } if topic == "/torque"));
    assert!(one_line(&e).contains("/torque"));
    // The refused channel was not made: its topic is still free.
    live.channel("/torque", "flexloop.Torque", r#"{"type":"object"}"#)
        .unwrap();
}

#[test]
fn an_address_beyond_loopback_is_refused_unless_allowed_and_so_are_no_clients() {
    // Refused before anything binds: no socket is opened beyond loopback.
    for addr in ["0.0.0.0:0", "[::]:0", "192.0.2.1:8765"] {
        let e = LiveView::start(addr.parse().unwrap(), LiveOptions::default()).unwrap_err();
        assert!(matches!(e, LiveError::NotLoopback(_)), "{e:?}");
        assert!(one_line(&e).contains("--live-allow-remote"));
    }
    // All of 127.0.0.0/8 is loopback.
    let view = LiveView::start("127.0.0.2:0".parse().unwrap(), LiveOptions::default()).unwrap();
    view.stop();
    let none = LiveOptions {
        max_clients: 0,
        ..LiveOptions::default()
    };
    let e = LiveView::start("127.0.0.1:0".parse().unwrap(), none).unwrap_err();
    assert!(matches!(e, LiveError::NoClients), "{e:?}");
    one_line(&e);
}
