//! At most `max_clients` are served at a time: one more is turned away
//! (503, closed) and counted, and once a client leaves, a new one is
//! served again.

use flexloop_live::{LiveOptions, LiveView};

use crate::client::{Client, TIMEOUT, wait_until};

#[test]
fn one_client_more_than_the_cap_is_turned_away_and_a_freed_place_is_served() {
    let options = LiveOptions {
        max_clients: 2,
        ..LiveOptions::default()
    };
    let view = LiveView::start("127.0.0.1:0".parse().unwrap(), options).unwrap();
    let mut a = Client::connect(view.local_addr());
    a.expect_op("serverInfo");
    let mut b = Client::connect(view.local_addr());
    b.expect_op("serverInfo");
    wait_until("two clients", || view.client_count() == 2);
    assert!(
        Client::connect_or_none(view.local_addr()).is_none(),
        "a third client is not served"
    );
    assert_eq!(view.refused_clients(), 1);
    assert_eq!(view.client_count(), 2);
    drop(a);
    wait_until("one client", || view.client_count() == 1);
    // The gate counts its own passage down when both sides have closed.
    let deadline = std::time::Instant::now() + TIMEOUT;
    let mut c = loop {
        if let Some(c) = Client::connect_or_none(view.local_addr()) {
            break c;
        }
        assert!(std::time::Instant::now() < deadline, "no place freed");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    c.expect_op("serverInfo");
    drop(b);
    view.stop();
}
