//! coop's log subscriber is the process's global one once installed, and a second
//! installation is refused without replacing it. (A test binary of its own: the global
//! subscriber is the process's.)

#[test]
fn the_subscriber_is_installed_once_and_a_second_is_refused() {
    assert!(
        !tracing::dispatcher::has_been_set(),
        "nothing installs a subscriber before the test"
    );
    coop::logging::try_init().expect("the first installation");
    assert!(tracing::dispatcher::has_been_set());
    let refused = coop::logging::try_init().expect_err("a second installation");
    assert_eq!(
        refused.to_string(),
        "a tracing subscriber was already installed in this process; it stays"
    );
}
