use super::*;
use nalgebra::Point2;

const ORIGINATOR: StationId = StationId(1);
const RECEIVER: StationId = StationId(2);
const OTHER: StationId = StationId(3);

fn service(id: StationId, config: DenConfig) -> DenService {
    DenService::new(config, id, StationType::Iav).unwrap()
}

fn report(validity_s: u32, sub_cause: SubCauseCode) -> EventReport {
    EventReport {
        cause: CauseCode::CollisionRisk,
        sub_cause,
        position: Position::from_metres(Point2::new(10.0, 2.0)).unwrap(),
        distance: Distance::from_metres(0.8).unwrap(),
        quality: InformationQuality::HIGHEST,
        validity: ValidityDuration::new(validity_s).unwrap(),
    }
}

fn ms(millis: u64) -> Timestamp {
    Timestamp(millis)
}

fn drain(service: &mut DenService) -> Vec<Denm> {
    core::iter::from_fn(|| service.poll_denm()).collect()
}

fn events(service: &mut DenService) -> Vec<(ActionId, EventChange)> {
    core::iter::from_fn(|| service.poll_event())
        .map(|event| (event.action_id, event.change))
        .collect()
}

/// Runs the originator from `from` to `to` in 10 ms steps, returning what it sent and when.
fn run(service: &mut DenService, from: u64, to: u64) -> Vec<(u64, Denm)> {
    let mut sent = Vec::new();
    for t in (from..=to).step_by(10) {
        service.handle_timeout(ms(t));
        sent.extend(drain(service).into_iter().map(|denm| (t, denm)));
    }
    sent
}

#[test]
fn trigger_is_sent_at_once_then_repeated_until_validity_ends() {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let action_id = origin.trigger(
        ms(1_000),
        report(2, SubCauseCode::LongitudinalCollisionRisk),
    );
    assert_eq!(action_id.originating_station_id, ORIGINATOR);
    let first = drain(&mut origin);
    assert_eq!(first.len(), 1);
    assert_eq!(first[0].message_type, DenmMessageType::Trigger);
    assert_eq!(first[0].management_container.detection_time, ms(1_000));

    let repeated = run(&mut origin, 1_010, 4_000);
    let times: Vec<u64> = repeated.iter().map(|(t, _)| *t).collect();
    // Every 500 ms until the validity of 2 s ends at 3 000 ms.
    assert_eq!(times, [1_500, 2_000, 2_500]);
    assert!(repeated.iter().all(|(_, denm)| *denm == first[0]));
    // The event expired at 3 000 ms: the originator is told, and it is no longer own.
    assert_eq!(events(&mut origin), [(action_id, EventChange::Expired)]);
    assert_eq!(origin.own_events().count(), 0);
    assert!(
        origin
            .update(ms(4_000), action_id, report(2, SubCauseCode::Unavailable))
            .is_err()
    );
}

#[test]
fn repetition_stops_after_its_duration_but_the_event_stays_valid() {
    let config = DenConfig {
        repetition_duration: Some(Duration::from_millis(1_200)),
        ..DenConfig::DEFAULT
    };
    let mut origin = service(ORIGINATOR, config);
    let action_id = origin.trigger(ms(0), report(10, SubCauseCode::Unavailable));
    drain(&mut origin);
    let times: Vec<u64> = run(&mut origin, 10, 5_000)
        .iter()
        .map(|(t, _)| *t)
        .collect();
    assert_eq!(times, [500, 1_000]);
    // Still an active own event: it can be updated, which restarts repetition.
    origin
        .update(ms(5_000), action_id, report(10, SubCauseCode::Unavailable))
        .unwrap();
    assert_eq!(drain(&mut origin)[0].message_type, DenmMessageType::Update);
    let times: Vec<u64> = run(&mut origin, 5_010, 8_000)
        .iter()
        .map(|(t, _)| *t)
        .collect();
    assert_eq!(times, [5_500, 6_000]);
}

#[test]
fn update_restarts_validity_and_cancel_repeats_the_terminate_three_times() {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let action_id = origin.trigger(ms(0), report(2, SubCauseCode::LongitudinalCollisionRisk));
    run(&mut origin, 0, 1_500);
    origin
        .update(
            ms(1_600),
            action_id,
            report(2, SubCauseCode::CrossingCollisionRisk),
        )
        .unwrap();
    let update = drain(&mut origin).remove(0);
    assert_eq!(update.message_type, DenmMessageType::Update);
    assert_eq!(update.management_container.action_id, action_id);
    assert_eq!(update.management_container.detection_time, ms(1_600));
    assert_eq!(
        update.situation_container.sub_cause_code,
        SubCauseCode::CrossingCollisionRisk
    );
    // Without the update the event would have expired at 2 000 ms; now at 3 600 ms.
    let times: Vec<u64> = run(&mut origin, 1_610, 3_040)
        .iter()
        .map(|(t, _)| *t)
        .collect();
    assert_eq!(times, [2_100, 2_600]);
    assert!(events(&mut origin).is_empty());

    origin.cancel(ms(3_050), action_id).unwrap();
    let terminate = drain(&mut origin).remove(0);
    assert_eq!(
        terminate.message_type,
        DenmMessageType::Terminate(Termination::Cancellation)
    );
    let repeats = run(&mut origin, 3_060, 6_000);
    assert_eq!(repeats.len(), 3);
    assert!(repeats.iter().all(|(_, denm)| *denm == terminate));
    assert_eq!(origin.next_wakeup(), None);
    assert!(origin.cancel(ms(6_000), action_id).is_err());
}

#[test]
fn receiver_learns_each_step_once_and_ignores_repetitions() {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let mut receiver = service(RECEIVER, DenConfig::DEFAULT);
    let action_id = origin.trigger(ms(0), report(5, SubCauseCode::Unavailable));
    let trigger = drain(&mut origin).remove(0);
    assert_eq!(receiver.handle_denm(ms(5), &trigger), Ok(true));
    assert_eq!(receiver.handle_denm(ms(505), &trigger), Ok(false));
    assert_eq!(events(&mut receiver), [(action_id, EventChange::Triggered)]);
    let active = receiver.active_event(action_id).unwrap();
    assert_eq!(active.first_heard, ms(5));
    assert_eq!(active.expires_at, ms(5_000));

    origin
        .update(ms(1_000), action_id, report(5, SubCauseCode::Unavailable))
        .unwrap();
    let update = drain(&mut origin).remove(0);
    assert_eq!(receiver.handle_denm(ms(1_005), &update), Ok(true));
    assert_eq!(events(&mut receiver), [(action_id, EventChange::Updated)]);
    assert_eq!(
        receiver.active_event(action_id).unwrap().expires_at,
        ms(6_000)
    );
    assert_eq!(receiver.active_event(action_id).unwrap().first_heard, ms(5));

    origin.cancel(ms(2_000), action_id).unwrap();
    let terminate = drain(&mut origin).remove(0);
    assert_eq!(receiver.handle_denm(ms(2_005), &terminate), Ok(true));
    assert_eq!(receiver.handle_denm(ms(2_505), &terminate), Ok(false));
    assert_eq!(
        events(&mut receiver),
        [(
            action_id,
            EventChange::Terminated(Termination::Cancellation)
        )]
    );
    assert_eq!(receiver.active_events().count(), 0);
    let stats = receiver.stats();
    assert_eq!(
        (stats.accepted, stats.repetitions, stats.refused),
        (3, 2, 0)
    );
}

/// The TRIGGER (at 0 ms, valid 60 s) and the TERMINATE (at 100 ms) of one event.
fn triggered_then_cancelled() -> (ActionId, Denm, Denm) {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let action_id = origin.trigger(ms(0), report(60, SubCauseCode::Unavailable));
    let trigger = drain(&mut origin).remove(0);
    origin.cancel(ms(100), action_id).unwrap();
    let terminate = drain(&mut origin).remove(0);
    (action_id, trigger, terminate)
}

#[test]
fn a_late_repetition_of_the_trigger_does_not_revive_a_terminated_event() {
    let (action_id, trigger, terminate) = triggered_then_cancelled();
    let mut receiver = service(RECEIVER, DenConfig::DEFAULT);

    receiver.handle_denm(ms(110), &trigger).unwrap();
    receiver.handle_denm(ms(120), &terminate).unwrap();
    assert_eq!(
        receiver.handle_denm(ms(130), &trigger),
        Err(DenmRefused::Stale { action_id })
    );
    assert_eq!(receiver.active_events().count(), 0);
    // The tombstone is kept while the trigger could still be valid (60 s), then forgotten.
    receiver.handle_timeout(ms(59_999));
    assert!(receiver.handle_denm(ms(59_999), &trigger).is_err());
    receiver.handle_timeout(ms(61_000));
    assert_eq!(receiver.next_wakeup(), None);
}

#[test]
fn a_terminate_heard_before_its_trigger_ends_the_event_without_reporting_it() {
    let (_, trigger, terminate) = triggered_then_cancelled();
    let mut receiver = service(RECEIVER, DenConfig::DEFAULT);
    assert_eq!(receiver.handle_denm(ms(110), &terminate), Ok(true));
    assert!(receiver.handle_denm(ms(120), &trigger).is_err());
    assert!(events(&mut receiver).is_empty());
    assert_eq!(receiver.active_events().count(), 0);
}

#[test]
fn an_update_is_enough_for_a_station_that_missed_the_trigger() {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let mut late = service(RECEIVER, DenConfig::DEFAULT);
    let action_id = origin.trigger(ms(0), report(5, SubCauseCode::Unavailable));
    drain(&mut origin);
    origin
        .update(ms(300), action_id, report(5, SubCauseCode::Unavailable))
        .unwrap();
    let update = drain(&mut origin).remove(0);
    assert_eq!(late.handle_denm(ms(310), &update), Ok(true));
    assert_eq!(events(&mut late), [(action_id, EventChange::Triggered)]);
}

#[test]
fn a_station_that_joins_late_learns_the_active_events_from_repetitions() {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let first = origin.trigger(ms(0), report(30, SubCauseCode::Unavailable));
    let second = origin.trigger(ms(200), report(30, SubCauseCode::InvolvingVulnerableUser));
    let ended = origin.trigger(ms(300), report(30, SubCauseCode::Unavailable));
    origin.cancel(ms(400), ended).unwrap();
    drain(&mut origin);
    run(&mut origin, 410, 9_990); // nobody listening yet

    let mut late = service(RECEIVER, DenConfig::DEFAULT);
    for (t, denm) in run(&mut origin, 10_000, 11_000) {
        late.handle_denm(ms(t + 2), &denm).unwrap();
    }
    let mut known: Vec<ActionId> = late.active_events().map(ActiveEvent::action_id).collect();
    known.sort();
    assert_eq!(known, [first, second]);
}

#[test]
fn validity_expiry_at_the_receiver() {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let mut receiver = service(RECEIVER, DenConfig::DEFAULT);
    let action_id = origin.trigger(ms(1_000), report(3, SubCauseCode::Unavailable));
    receiver
        .handle_denm(ms(1_010), &drain(&mut origin)[0])
        .unwrap();
    events(&mut receiver);
    assert_eq!(receiver.next_wakeup(), Some(ms(4_000)));
    receiver.handle_timeout(ms(3_999));
    assert!(events(&mut receiver).is_empty());
    receiver.handle_timeout(ms(4_000));
    assert_eq!(events(&mut receiver), [(action_id, EventChange::Expired)]);
    assert_eq!(receiver.active_events().count(), 0);
}

#[test]
fn an_expired_denm_and_one_from_the_future_are_refused() {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let mut receiver = service(RECEIVER, DenConfig::DEFAULT);
    origin.trigger(ms(10_000), report(3, SubCauseCode::Unavailable));
    let trigger = drain(&mut origin).remove(0);
    assert!(matches!(
        receiver.handle_denm(ms(13_000), &trigger),
        Err(DenmRefused::Expired { .. })
    ));
    assert!(matches!(
        receiver.handle_denm(ms(7_999), &trigger),
        Err(DenmRefused::FromTheFuture { .. })
    ));
    // Within the allowed skew of 2 s it is taken.
    assert_eq!(receiver.handle_denm(ms(8_000), &trigger), Ok(true));
    assert_eq!(receiver.stats().refused, 2);
}

#[test]
fn negation_by_another_station_ends_the_event_everywhere() {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let mut negator = service(OTHER, DenConfig::DEFAULT);
    let mut receiver = service(RECEIVER, DenConfig::DEFAULT);
    let action_id = origin.trigger(ms(0), report(30, SubCauseCode::Unavailable));
    let trigger = drain(&mut origin).remove(0);
    negator.handle_denm(ms(5), &trigger).unwrap();
    receiver.handle_denm(ms(5), &trigger).unwrap();
    events(&mut negator);
    events(&mut receiver);

    // The negator cannot negate what it does not know, nor cancel another's event.
    let unknown = ActionId {
        originating_station_id: ORIGINATOR,
        sequence_number: SequenceNumber(99),
    };
    assert_eq!(
        negator.negate(ms(900), unknown),
        Err(DenError::NotReceivedActive(unknown))
    );
    assert!(negator.cancel(ms(900), action_id).is_err());
    negator.negate(ms(1_000), action_id).unwrap();
    let negation = drain(&mut negator).remove(0);
    assert_eq!(negation.station_id, OTHER);
    assert_eq!(
        negation.message_type,
        DenmMessageType::Terminate(Termination::Negation)
    );
    assert_eq!(negation.management_container.action_id, action_id);
    assert_eq!(
        events(&mut negator),
        [(action_id, EventChange::Terminated(Termination::Negation))]
    );

    assert_eq!(receiver.handle_denm(ms(1_005), &negation), Ok(true));
    assert_eq!(
        events(&mut receiver),
        [(action_id, EventChange::Terminated(Termination::Negation))]
    );
    // The originator hears it too: its event ends and stops repeating.
    assert_eq!(origin.handle_denm(ms(1_005), &negation), Ok(true));
    assert_eq!(
        events(&mut origin),
        [(action_id, EventChange::Terminated(Termination::Negation))]
    );
    assert_eq!(origin.own_events().count(), 0);
    assert!(run(&mut origin, 1_010, 3_000).is_empty());
    // The negator repeats its negation three times, then is done.
    assert_eq!(run(&mut negator, 1_010, 5_000).len(), 3);
}

#[test]
fn only_the_originator_triggers_updates_and_cancels_and_it_cannot_negate() {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let mut receiver = service(RECEIVER, DenConfig::DEFAULT);
    origin.trigger(ms(0), report(30, SubCauseCode::Unavailable));
    let trigger = drain(&mut origin).remove(0);
    let mut forged = trigger.clone();
    forged.station_id = OTHER;
    assert_eq!(
        receiver.handle_denm(ms(5), &forged),
        Err(DenmRefused::NotOriginator {
            sender: OTHER,
            originator: ORIGINATOR
        })
    );
    let mut self_negation = trigger.clone();
    self_negation.message_type = DenmMessageType::Terminate(Termination::Negation);
    assert!(matches!(
        receiver.handle_denm(ms(5), &self_negation),
        Err(DenmRefused::NotOriginator { .. })
    ));
    assert_eq!(receiver.active_events().count(), 0);
}

#[test]
fn a_full_table_refuses_new_events_but_makes_room_by_forgetting_ended_ones() {
    let config = DenConfig {
        max_events: 2,
        ..DenConfig::DEFAULT
    };
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    let mut receiver = service(RECEIVER, config);
    let mut triggers = Vec::new();
    for i in 0..3 {
        origin.trigger(ms(i), report(30, SubCauseCode::Unavailable));
        triggers.push(drain(&mut origin).remove(0));
    }
    receiver.handle_denm(ms(10), &triggers[0]).unwrap();
    receiver.handle_denm(ms(10), &triggers[1]).unwrap();
    assert_eq!(
        receiver.handle_denm(ms(10), &triggers[2]),
        Err(DenmRefused::TableFull { max: 2 })
    );
    let first = triggers[0].management_container.action_id;
    origin.cancel(ms(20), first).unwrap();
    receiver
        .handle_denm(ms(21), &drain(&mut origin)[0])
        .unwrap();
    assert_eq!(receiver.handle_denm(ms(22), &triggers[2]), Ok(true));
    assert_eq!(receiver.active_events().count(), 2);
}

#[test]
fn own_echoes_are_ignored() {
    let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
    origin.trigger(ms(0), report(30, SubCauseCode::Unavailable));
    let trigger = drain(&mut origin).remove(0);
    assert_eq!(origin.handle_denm(ms(1), &trigger), Ok(false));
    assert_eq!(origin.active_events().count(), 0);
    assert_eq!(origin.own_events().count(), 1);
}

use proptest::prelude::*;

proptest! {
    /// Whatever order the messages of an event's life arrive in, and whatever is lost, a
    /// receiver that hears the last one ends in the state of the originator.
    #[test]
    fn the_table_converges_whatever_the_order(
        order in proptest::sample::subsequence((0..6usize).collect::<Vec<_>>(), 0..=6)
            .prop_shuffle(),
        terminated in proptest::bool::ANY,
    ) {
        let mut origin = service(ORIGINATOR, DenConfig::DEFAULT);
        let action_id = origin.trigger(ms(0), report(60, SubCauseCode::Unavailable));
        for t in 1..5u64 {
            origin.update(ms(t * 100), action_id, report(60, SubCauseCode::Unavailable)).unwrap();
        }
        if terminated {
            origin.cancel(ms(600), action_id).unwrap();
        } else {
            origin.update(ms(600), action_id, report(60, SubCauseCode::LateralCollisionRisk)).unwrap();
        }
        let sent = drain(&mut origin);
        prop_assert_eq!(sent.len(), 6);
        let last = sent[5].clone();

        let mut receiver = service(RECEIVER, DenConfig::DEFAULT);
        for &i in &order {
            let _ = receiver.handle_denm(ms(1_000), &sent[i]);
        }
        let _ = receiver.handle_denm(ms(1_000), &last);
        match receiver.active_event(action_id) {
            Some(event) => {
                prop_assert!(!terminated);
                prop_assert_eq!(&event.denm, &last);
            }
            None => prop_assert!(terminated),
        }
        // Nothing is reported after the end, and at most one Triggered.
        let changes: Vec<EventChange> = events(&mut receiver).into_iter().map(|(_, c)| c).collect();
        prop_assert!(changes.iter().filter(|c| **c == EventChange::Triggered).count() <= 1);
        if terminated {
            prop_assert!(matches!(changes.last(), None | Some(EventChange::Terminated(_))));
        }
    }
}
