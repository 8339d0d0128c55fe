//! What the real-time path does with the ports besides waiting: send,
//! publish and wake, connect to the peer's ports, and the texts of their
//! errors.
//!
//! Hot path: no allocation, no lock of ours, no logging, no panic here.

use core::fmt::Debug;

use iceoryx2::port::notifier::{Notifier, NotifierNotifyError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::{ConnectionFailure, UpdateConnections};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::ZeroCopySend;

use crate::error::IpcError;
use crate::pooled::Svc;

fn connection_err(e: ConnectionFailure) -> &'static str {
    match e {
        ConnectionFailure::FailedToEstablishConnection(_) => {
            "the connection to the peer could not be established"
        }
        ConnectionFailure::UnableToMapSendersDataSegment(_) => {
            "the peer's data segment could not be mapped"
        }
    }
}

pub(crate) fn loan_err(e: LoanError) -> &'static str {
    match e {
        LoanError::OutOfMemory => "the data segment is out of memory",
        LoanError::ExceedsMaxLoans => "too many samples are loaned",
        LoanError::ExceedsMaxLoanSize => "the sample exceeds the maximum loan size",
        LoanError::InternalFailure => "internal iceoryx2 failure while loaning",
    }
}

pub(crate) fn send_err(e: SendError) -> &'static str {
    match e {
        SendError::ConnectionBrokenSinceSenderNoLongerExists => "the publisher no longer exists",
        SendError::ConnectionCorrupted => "the connection to the subscriber is corrupted",
        SendError::LoanError(e) => loan_err(e),
        SendError::ConnectionError(e) => connection_err(e),
        SendError::UnableToDeliver => "the sample could not be delivered",
        SendError::InternalError => "internal iceoryx2 failure while sending",
    }
}

/// Connects every port to the peer ports that exist now. iceoryx2 does it
/// lazily on a port's next publish, notify or receive after a peer
/// appears, and allocates there; a process that calls this once its peer
/// is known to be up keeps that work out of its loop.
pub(crate) fn connect_all(ports: &[&dyn UpdateConnections]) -> Result<(), IpcError> {
    for p in ports {
        p.update_connections()
            .map_err(|e| IpcError::Connect(connection_err(e)))?;
    }
    Ok(())
}

pub(crate) fn receive_err(e: ReceiveError) -> &'static str {
    match e {
        ReceiveError::ExceedsMaxBorrows => "too many samples are borrowed",
        ReceiveError::ConnectionFailure(e) => connection_err(e),
    }
}

fn notify_err(e: NotifierNotifyError) -> &'static str {
    match e {
        NotifierNotifyError::EventIdOutOfBounds => "the event id is out of bounds",
        NotifierNotifyError::MissedDeadline => "the event deadline was missed",
        NotifierNotifyError::UnableToAcquireElapsedTime => "the elapsed time is unavailable",
        NotifierNotifyError::InvalidListenerKey => "the listener key is invalid",
    }
}

/// Publishes `value` zero-copy: loan a chunk of shared memory, write, send,
/// then wake the peer's listener.
pub(crate) fn publish<T: Debug + ZeroCopySend + Copy>(
    publisher: &Publisher<Svc, T, ()>,
    notifier: &Notifier<Svc>,
    value: &T,
) -> Result<(), IpcError> {
    send(publisher, value)?;
    notifier
        .notify()
        .map_err(|e| IpcError::Notify(notify_err(e)))?;
    Ok(())
}

/// Loans a chunk of shared memory, writes `value`, sends it (no wake-up).
pub(crate) fn send<T: Debug + ZeroCopySend + Copy>(
    publisher: &Publisher<Svc, T, ()>,
    value: &T,
) -> Result<(), IpcError> {
    let sample = publisher
        .loan_uninit()
        .map_err(|e| IpcError::Publish(loan_err(e)))?;
    let sample = sample.write_payload(*value);
    sample.send().map_err(|e| IpcError::Publish(send_err(e)))?;
    Ok(())
}
