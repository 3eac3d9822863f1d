//! Exhaustive exploration of the real `Negotiator`s (docs/protocol.md, "How it is
//! verified"): 2 and 3 vehicles at one intersection, every schedule of their messages with
//! losses, duplicates, late copies and a crash, on a depth-first search over fingerprinted
//! states.
//!
//! One file, though long: the model's state, its transitions, the properties checked in
//! every state and the runs over them are one argument, read together.
//!
//! The model:
//! - Time runs in ticks of one retransmit interval (100 ms by default). A message sent
//!   during tick t arrives during tick t + 1, or during t + 2 if the fault budget makes it
//!   late. MCMs go to every other station, ACK_MCMs to the vehicle they answer.
//! - Within a tick, each station handles its arrivals in every possible order, with its
//!   timer firing before, between or after them. A granted vehicle enters at some point of
//!   the tick after its grant. Stations act concurrently: their orders are independent.
//! - At the start of a tick, a vehicle due to arrive asks to cross, and a vehicle that has
//!   been inside `inside_ticks` leaves. Each vehicle crosses once.
//! - Faults, each within its budget: a copy lost; a copy doubled (the second arrives one
//!   tick late); a copy late by one tick (it arrives after later messages: reordering); a
//!   vehicle that crashes at any point of a tick (fail-stop). A vehicle that has crossed
//!   matters to no one any more: copies for it are dropped.
//! - A bystander, a station taking no part, is heard by everyone at the start of each
//!   tick: it shows that their reception works, so that a crashed holder's claim lapses.
//! - Links: by default every station has heard the site (the bystander) for a lease
//!   before the first tick. A station may instead start deaf, its links coming up at a
//!   later tick (every combination of the given ticks is explored): until then it hears
//!   no one, the bystander neither, and no one hears it.
//!
//! Checked at the end of every tick: no two vehicles with conflicting maneuvers inside at
//! once (a vehicle that crashes inside counts until the end of that tick; after that, what
//! keeps others off it is the sensor layer, docs/protocol.md); and no run reaches
//! `horizon` without every live vehicle having crossed. Faults are finite, so the second
//! is "every request eventually crosses under fair delivery", bounded: no deadlock, no
//! livelock, no starvation.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::hash::{DefaultHasher, Hash, Hasher};
use std::time::{Duration, Instant};

use coop_core::codes::{Direction, StationType};
use coop_core::ids::{EntryArm, IntersectionId, StationId, TaskPriority, Urgency};
use coop_core::message::{ManeuverContainer, Message};
use coop_core::position::Position;
use coop_core::services::negotiation::{
    CrossingRequest, NegotiationConfig, Negotiator, Policy, Status,
};
use coop_core::units::{Eta, Timestamp};

const INTERSECTION: IntersectionId = IntersectionId(1);
const SUPERVISOR: StationId = StationId(100);
const BYSTANDER: StationId = StationId(200);

/// What is explored.
#[derive(Debug, Clone)]
struct Model {
    vehicles: usize,
    policy: PolicyKind,
    /// The negotiation parameters; a tick is their retransmit interval.
    config: NegotiationConfig,
    /// The ticks at which a vehicle may arrive; every combination is explored.
    arrivals: Vec<u32>,
    /// Each vehicle's task priority.
    priorities: Vec<u8>,
    inside_ticks: u32,
    budget: Faults,
    /// The last tick a run may reach without every live vehicle having crossed.
    horizon: u32,
    /// Whether every station hears, at the start of each tick, a station that takes no
    /// part (its CAMs): the evidence that its reception works, without which a silent
    /// claim never lapses. Its messages are not subject to the faults.
    bystander: bool,
    /// The ticks at which a station's links may come up (0: up, and the site heard, from
    /// before the first tick); every combination over the stations is explored.
    links_up: Vec<u32>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PolicyKind {
    PriorityRules,
    StrongCooperation,
    Supervisor,
}

/// Fault counts: a budget, or what a run has used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
struct Faults {
    losses: u8,
    duplicates: u8,
    late: u8,
    crashes: u8,
}

impl Faults {
    const NONE: Self = Self {
        losses: 0,
        duplicates: 0,
        late: 0,
        crashes: 0,
    };

    fn plus(self, other: Self) -> Self {
        Self {
            losses: self.losses + other.losses,
            duplicates: self.duplicates + other.duplicates,
            late: self.late + other.late,
            crashes: self.crashes + other.crashes,
        }
    }

    fn within(self, budget: Self) -> bool {
        self.losses <= budget.losses
            && self.duplicates <= budget.duplicates
            && self.late <= budget.late
            && self.crashes <= budget.crashes
    }
}

impl Model {
    fn new(vehicles: usize, policy: PolicyKind, budget: Faults) -> Self {
        let policy_config = match policy {
            PolicyKind::PriorityRules => Policy::PriorityRules,
            PolicyKind::StrongCooperation => Policy::StrongCooperation,
            PolicyKind::Supervisor => {
                Policy::Supervisor(BTreeMap::from([(INTERSECTION, SUPERVISOR)]))
            }
        };
        Self {
            vehicles,
            policy,
            config: NegotiationConfig::new(policy_config),
            arrivals: vec![0, 1],
            priorities: vec![0; vehicles],
            inside_ticks: 1,
            budget,
            horizon: 60,
            bystander: true,
            links_up: vec![0],
        }
    }

    /// The stations: the vehicles, and the supervisor under its policy.
    fn stations(&self) -> usize {
        self.vehicles + usize::from(self.policy == PolicyKind::Supervisor)
    }

    /// How long the stations with links up from the start have heard the site before
    /// the first tick: long enough to hear it.
    fn heard_before(&self) -> u64 {
        self.config.hearing.map_or(0, |hearing| {
            u64::try_from(hearing.as_millis()).expect("short")
        })
    }

    fn tick_ms(&self) -> u64 {
        u64::try_from(self.config.retransmit_interval.as_millis()).expect("a short interval")
    }

    fn request(&self, vehicle: usize) -> CrossingRequest {
        CrossingRequest {
            maneuver: ManeuverContainer {
                id_intersection: INTERSECTION,
                direction: Direction::Straight,
                entry_arm: EntryArm(u8::try_from(vehicle).expect("a few vehicles")),
            },
            priority: TaskPriority(self.priorities[vehicle]),
            urgency: Urgency(0),
            eta: Eta::new(0).expect("in range"),
        }
    }

    fn station_id(&self, node: usize) -> StationId {
        if node == self.vehicles {
            SUPERVISOR
        } else {
            StationId(u32::try_from(node + 1).expect("a few vehicles"))
        }
    }
}

/// Where a vehicle is in its one crossing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Phase {
    /// Will ask at this tick.
    Arriving(u32),
    /// Asked; waiting or granted (the negotiator says which).
    Asking,
    /// Entered at this tick.
    Inside(u32),
    Crossed,
    /// Crashed; if inside at the time, during which tick.
    Crashed(Option<u32>),
    /// The supervisor beacon.
    Beacon,
}

impl Phase {
    fn is_gone(self) -> bool {
        matches!(self, Self::Crossed | Self::Crashed(_))
    }
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct Node {
    negotiator: Negotiator,
    phase: Phase,
}

/// A copy on its way: the tick it arrives in, its recipient, and the message's index in
/// [`Explorer::messages`].
type InFlight = (u32, u8, u32);

/// The site at the start of a tick, before anything of that tick happened.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct State {
    tick: u32,
    nodes: Vec<Node>,
    /// Sorted, so that the same copies make the same state.
    in_flight: Vec<InFlight>,
    used: Faults,
    /// The tick each station's links come up.
    links_up: Vec<u32>,
}

/// What one station can have done by the end of a tick.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct Outcome {
    node: Node,
    /// The messages it sent (indices, sorted).
    sent: Vec<u32>,
    crashed: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Property {
    /// Two conflicting vehicles inside at once.
    Safety,
    /// A live vehicle had not crossed by the horizon.
    Progress,
}

#[derive(Debug)]
struct Violation {
    property: Property,
    /// The ticks of the run, first to last.
    trace: Vec<String>,
}

#[derive(Debug)]
struct Report {
    /// Distinct states at tick boundaries.
    states: u64,
    /// Successors generated (a successor is one tick of every station at once).
    transitions: u64,
    /// Runs ended with every live vehicle across.
    finished: u64,
    /// The latest tick a run needed to finish.
    last_tick: u32,
    elapsed: Duration,
    violation: Option<Violation>,
}

/// A station's tick: the tick, the station, whether its links are up, where it starts,
/// and its arrivals.
type OutcomeKey = (u32, usize, bool, Node, Vec<u32>);

struct Explorer<'m> {
    model: &'m Model,
    /// Every distinct message sent so far, so that states hold small indices.
    messages: Vec<Message>,
    message_index: HashMap<Message, u32>,
    /// What a station can do in a tick depends only on the tick, the station, whether its
    /// links are up and its arrivals; many states share them.
    outcome_cache: HashMap<OutcomeKey, Vec<Outcome>>,
}

impl<'m> Explorer<'m> {
    fn new(model: &'m Model) -> Self {
        Self {
            model,
            messages: Vec::new(),
            message_index: HashMap::new(),
            outcome_cache: HashMap::new(),
        }
    }

    fn now(&self, tick: u32) -> Timestamp {
        Timestamp(self.model.heard_before() + u64::from(tick) * self.model.tick_ms())
    }

    fn intern(&mut self, message: Message) -> u32 {
        if let Some(&index) = self.message_index.get(&message) {
            return index;
        }
        let index = u32::try_from(self.messages.len()).expect("fewer than 2^32 messages");
        self.messages.push(message.clone());
        self.message_index.insert(message, index);
        index
    }

    /// One state per combination of arrival ticks and of link ticks.
    fn initial_states(&self) -> Vec<State> {
        let model = self.model;
        let arrivals = combinations(&model.arrivals, model.vehicles);
        let links = combinations(&model.links_up, model.stations());
        let mut states = Vec::new();
        for arrivals in &arrivals {
            for links_up in &links {
                let mut nodes: Vec<Node> = arrivals
                    .iter()
                    .enumerate()
                    .map(|(vehicle, &at)| {
                        self.node(vehicle, StationType::Iav, Phase::Arriving(at), links_up)
                    })
                    .collect();
                if model.policy == PolicyKind::Supervisor {
                    let beacon =
                        self.node(model.vehicles, StationType::Beacon, Phase::Beacon, links_up);
                    nodes.push(beacon);
                }
                states.push(State {
                    tick: 0,
                    nodes,
                    in_flight: Vec::new(),
                    used: Faults::NONE,
                    links_up: links_up.clone(),
                });
            }
        }
        states
    }

    fn node(
        &self,
        index: usize,
        station_type: StationType,
        phase: Phase,
        links_up: &[u32],
    ) -> Node {
        let mut negotiator = Negotiator::new(
            self.model.config.clone(),
            self.model.station_id(index),
            station_type,
            Position::ORIGIN,
        )
        .expect("a valid configuration");
        // Up from the start: it has heard the site for a while already.
        if self.model.bystander && links_up[index] == 0 {
            negotiator.heard_from(Timestamp(0), BYSTANDER);
        }
        Node { negotiator, phase }
    }

    /// Every distinct way station `index` can go through tick `tick`, given its arrivals.
    fn outcomes(
        &mut self,
        tick: u32,
        index: usize,
        linked: bool,
        node: &Node,
        arrivals: &[u32],
    ) -> Vec<Outcome> {
        let now = self.now(tick);
        let mut start = node.clone();
        match start.phase {
            Phase::Crashed(_) => {
                return vec![Outcome {
                    node: start,
                    sent: Vec::new(),
                    crashed: false,
                }];
            }
            Phase::Inside(since) if tick >= since + self.model.inside_ticks => {
                start.negotiator.exited(now).expect("inside");
                start.phase = Phase::Crossed;
            }
            Phase::Arriving(at) if at == tick => {
                let request = self.model.request(index);
                start.negotiator.request(now, request).expect("idle");
                start.phase = Phase::Asking;
            }
            _ => {}
        }
        if self.model.bystander && linked {
            start.negotiator.heard_from(now, BYSTANDER);
        }
        let can_crash = self.model.budget.crashes > 0 && start.phase != Phase::Beacon;
        // A local search: (station, arrivals left, timer fired, messages sent).
        let mut sent = Vec::new();
        self.drain(&mut start, &mut sent);
        let first = (start, arrivals.to_vec(), false, sent);
        let mut seen = HashSet::new();
        let mut outcomes = HashSet::new();
        let mut stack = vec![first];
        while let Some((node, left, timer, sent)) = stack.pop() {
            if !seen.insert((node.clone(), left.clone(), timer, sent.clone())) {
                continue;
            }
            let live = matches!(node.phase, Phase::Asking | Phase::Inside(_));
            if can_crash && live {
                let mut crashed = node.clone();
                let inside = matches!(node.phase, Phase::Inside(_)).then_some(tick);
                crashed.phase = Phase::Crashed(inside);
                let mut sent = sent.clone();
                sent.sort_unstable();
                outcomes.insert(Outcome {
                    node: crashed,
                    sent,
                    crashed: true,
                });
            }
            let granted =
                node.phase == Phase::Asking && node.negotiator.status() == Status::Granted;
            if granted {
                let mut next = node.clone();
                next.negotiator.entered(now).expect("granted");
                next.phase = Phase::Inside(tick);
                let mut sent = sent.clone();
                self.drain(&mut next, &mut sent);
                stack.push((next, left.clone(), timer, sent));
            }
            if !timer {
                let mut next = node.clone();
                next.negotiator.handle_timeout(now);
                let mut sent = sent.clone();
                self.drain(&mut next, &mut sent);
                stack.push((next, left.clone(), true, sent));
            }
            for (position, &message) in left.iter().enumerate() {
                if position > 0 && left[position - 1] == message {
                    continue; // the same message twice: one choice
                }
                let mut next = node.clone();
                match &self.messages[message as usize] {
                    Message::Mcm(mcm) => next.negotiator.handle_mcm(now, mcm),
                    Message::AckMcm(ack) => next.negotiator.handle_ack(now, ack),
                    other => unreachable!("the negotiator sends no {:?}", other.kind()),
                }
                let mut sent = sent.clone();
                self.drain(&mut next, &mut sent);
                let mut left = left.clone();
                left.remove(position);
                stack.push((next, left, timer, sent));
            }
            if timer && left.is_empty() && !granted {
                let mut sent = sent;
                sent.sort_unstable();
                outcomes.insert(Outcome {
                    node,
                    sent,
                    crashed: false,
                });
            }
        }
        outcomes.into_iter().collect()
    }

    fn drain(&mut self, node: &mut Node, sent: &mut Vec<u32>) {
        while let Some(message) = node.negotiator.poll_transmit() {
            sent.push(self.intern(message));
        }
    }

    /// Every state one tick after `state`.
    fn successors(&mut self, state: &State) -> Vec<State> {
        let tick = state.tick;
        let per_node: Vec<Vec<Outcome>> = (0..state.nodes.len())
            .map(|index| {
                let to = u8::try_from(index).expect("a few stations");
                let arrivals: Vec<u32> = state
                    .in_flight
                    .iter()
                    .filter(|&&(at, recipient, _)| at == tick && recipient == to)
                    .map(|&(_, _, message)| message)
                    .collect();
                let linked = tick >= state.links_up[index];
                let key = (tick, index, linked, state.nodes[index].clone(), arrivals);
                if let Some(outcomes) = self.outcome_cache.get(&key) {
                    return outcomes.clone();
                }
                let outcomes = self.outcomes(tick, index, linked, &key.3, &key.4);
                self.outcome_cache.insert(key, outcomes.clone());
                outcomes
            })
            .collect();
        let still_late: Vec<InFlight> = state
            .in_flight
            .iter()
            .copied()
            .filter(|&(at, _, _)| at > tick)
            .collect();
        let mut out = Vec::new();
        let mut choice = vec![0usize; per_node.len()];
        loop {
            let outcomes: Vec<&Outcome> = choice
                .iter()
                .enumerate()
                .map(|(node, &pick)| &per_node[node][pick])
                .collect();
            let crashes = u8::try_from(outcomes.iter().filter(|o| o.crashed).count()).expect("few");
            let used = state.used.plus(Faults {
                crashes,
                ..Faults::NONE
            });
            if used.within(self.model.budget) {
                self.combine(state, &outcomes, &still_late, used, &mut out);
            }
            // The next combination, like an odometer.
            let mut position = 0;
            loop {
                if position == choice.len() {
                    return out;
                }
                choice[position] += 1;
                if choice[position] < per_node[position].len() {
                    break;
                }
                choice[position] = 0;
                position += 1;
            }
        }
    }

    /// The states after a tick in which each station did what `outcomes` says, under every
    /// placement of the faults still in the budget on the copies sent.
    fn combine(
        &self,
        state: &State,
        outcomes: &[&Outcome],
        still_late: &[InFlight],
        used: Faults,
        out: &mut Vec<State>,
    ) {
        let tick = state.tick;
        let nodes: Vec<Node> = outcomes
            .iter()
            .map(|outcome| outcome.node.clone())
            .collect();
        let mut copies: Vec<(u8, u32)> = Vec::new();
        for (from, outcome) in outcomes.iter().enumerate() {
            for &message in &outcome.sent {
                let recipients: Vec<usize> = match &self.messages[message as usize] {
                    Message::AckMcm(ack) => (0..nodes.len())
                        .filter(|&to| self.model.station_id(to) == ack.destinater.station_id)
                        .collect(),
                    _ => (0..nodes.len()).filter(|&to| to != from).collect(),
                };
                let linked = |to: usize| tick >= state.links_up[from].max(state.links_up[to]);
                for to in recipients {
                    if !nodes[to].phase.is_gone() && linked(to) {
                        copies.push((u8::try_from(to).expect("a few stations"), message));
                    }
                }
            }
        }
        let in_flight: Vec<InFlight> = still_late
            .iter()
            .copied()
            .filter(|&(_, to, _)| !nodes[usize::from(to)].phase.is_gone())
            .collect();
        let next = State {
            tick: tick + 1,
            nodes,
            in_flight,
            used,
            links_up: state.links_up.clone(),
        };
        self.place_faults(next, &copies, out);
    }

    /// Puts `copies` in flight under every combination of faults the budget allows.
    fn place_faults(&self, base: State, copies: &[(u8, u32)], out: &mut Vec<State>) {
        let budget = self.model.budget;
        let (soon, late) = (base.tick, base.tick + 1);
        let mut partial = vec![base];
        for &(to, message) in copies {
            let mut next = Vec::with_capacity(partial.len() * 4);
            for state in partial {
                let used = state.used;
                if used.losses < budget.losses {
                    let mut lost = state.clone();
                    lost.used.losses += 1;
                    next.push(lost);
                }
                if used.duplicates < budget.duplicates {
                    let mut doubled = state.clone();
                    doubled.used.duplicates += 1;
                    doubled
                        .in_flight
                        .extend([(soon, to, message), (late, to, message)]);
                    next.push(doubled);
                }
                if used.late < budget.late {
                    let mut delayed = state.clone();
                    delayed.used.late += 1;
                    delayed.in_flight.push((late, to, message));
                    next.push(delayed);
                }
                let mut state = state;
                state.in_flight.push((soon, to, message));
                next.push(state);
            }
            partial = next;
        }
        out.extend(partial.into_iter().map(|mut state| {
            state.in_flight.sort_unstable();
            state
        }));
    }

    fn is_finished(state: &State) -> bool {
        state.nodes.iter().all(|node| {
            matches!(
                node.phase,
                Phase::Crossed | Phase::Crashed(_) | Phase::Beacon
            )
        })
    }

    /// The vehicles inside during the tick that led to `state` (one that left at its start
    /// was inside during the tick before, and checked then).
    fn conflict_inside(&self, state: &State) -> bool {
        let previous = state.tick - 1;
        let inside: Vec<usize> = (0..self.model.vehicles)
            .filter(|&v| match state.nodes[v].phase {
                Phase::Inside(_) => true,
                // A vehicle that crashed inside during that tick may have done so after
                // another one entered.
                Phase::Crashed(inside) => inside == Some(previous),
                _ => false,
            })
            .collect();
        let table = &self.model.config.default_conflicts;
        inside.iter().enumerate().any(|(i, &a)| {
            inside[i + 1..].iter().any(|&b| {
                table.conflicts(
                    &self.model.request(a).maneuver,
                    &self.model.request(b).maneuver,
                )
            })
        })
    }

    fn check(&self, state: &State) -> Option<Property> {
        if self.conflict_inside(state) {
            Some(Property::Safety)
        } else if !Self::is_finished(state) && state.tick > self.model.horizon {
            Some(Property::Progress)
        } else {
            None
        }
    }

    /// Depth-first search from every initial state; stops at the first violation.
    fn run(mut self) -> Report {
        let started = Instant::now();
        let mut visited: HashSet<u128> = HashSet::new();
        let mut report = Report {
            states: 0,
            transitions: 0,
            finished: 0,
            last_tick: 0,
            elapsed: Duration::ZERO,
            violation: None,
        };
        let initial = self.initial_states();
        // Frames: a state, its successors, how many were taken.
        let mut stack: Vec<(State, Vec<State>, usize)> = Vec::new();
        for state in initial {
            if visited.insert(fingerprint(&state)) {
                report.states += 1;
                let successors = self.successors(&state);
                stack.push((state, successors, 0));
            }
            while let Some((_, successors, taken)) = stack.last_mut() {
                let Some(next) = successors.get(*taken) else {
                    stack.pop();
                    continue;
                };
                *taken += 1;
                report.transitions += 1;
                if !visited.insert(fingerprint(next)) {
                    continue;
                }
                report.states += 1;
                let next = next.clone();
                if let Some(property) = self.check(&next) {
                    let trace = stack
                        .iter()
                        .map(|(state, _, _)| self.describe(state))
                        .chain([self.describe(&next)])
                        .collect();
                    report.violation = Some(Violation { property, trace });
                    report.elapsed = started.elapsed();
                    return report;
                }
                if Self::is_finished(&next) {
                    report.finished += 1;
                    report.last_tick = report.last_tick.max(next.tick);
                    continue;
                }
                let successors = self.successors(&next);
                stack.push((next, successors, 0));
            }
        }
        report.elapsed = started.elapsed();
        report
    }

    fn describe(&self, state: &State) -> String {
        let nodes: Vec<String> = state
            .nodes
            .iter()
            .map(|node| format!("{:?}/{:?}", node.phase, node.negotiator.status()))
            .collect();
        let copies: Vec<String> = state
            .in_flight
            .iter()
            .map(|&(at, to, message)| {
                format!(
                    "{} → node {to} at {at}",
                    summary(&self.messages[message as usize])
                )
            })
            .collect();
        format!(
            "tick {} [{}] faults used {:?}; in flight: {}",
            state.tick,
            nodes.join(", "),
            state.used,
            copies.join("; ")
        )
    }
}

/// Every sequence of `length` values taken from `choices`.
fn combinations(choices: &[u32], length: usize) -> Vec<Vec<u32>> {
    let mut all = vec![Vec::new()];
    for _ in 0..length {
        all = all
            .into_iter()
            .flat_map(|prefix: Vec<u32>| {
                choices.iter().map(move |&choice| {
                    let mut next = prefix.clone();
                    next.push(choice);
                    next
                })
            })
            .collect();
    }
    all
}

/// A 128-bit fingerprint of a state: two independently salted hashes. Among 10⁸ states the
/// chance that two distinct ones collide is about 10⁻²².
fn fingerprint(state: &State) -> u128 {
    let half = |salt: u64| {
        let mut hasher = DefaultHasher::new();
        salt.hash(&mut hasher);
        state.hash(&mut hasher);
        hasher.finish()
    };
    (u128::from(half(0x9e37_79b9_7f4a_7c15)) << 64) | u128::from(half(0xc2b2_ae3d_27d4_eb4f))
}

fn summary(message: &Message) -> String {
    match message {
        Message::Mcm(mcm) => format!(
            "MCM {:?} r{} from {}",
            mcm.phase, mcm.request_id.0, mcm.station_id.0
        ),
        Message::AckMcm(ack) => format!(
            "ACK {} r{} from {} to {}",
            if ack.ack_mcm_response {
                "accept"
            } else {
                "refuse"
            },
            ack.request_id.0,
            ack.station_id.0,
            ack.destinater.station_id.0
        ),
        other => format!("{:?}", other.kind()),
    }
}

fn explore(model: &Model) -> Report {
    let report = Explorer::new(model).run();
    println!(
        "{} vehicles, {:?}, priorities {:?}, arrivals at ticks {:?}, links up at ticks {:?}, \
         budget {:?}: {} states, {} transitions, {} finished runs, last finish at tick {}, \
         {:.1} s",
        model.vehicles,
        model.policy,
        model.priorities,
        model.arrivals,
        model.links_up,
        model.budget,
        report.states,
        report.transitions,
        report.finished,
        report.last_tick,
        report.elapsed.as_secs_f64()
    );
    report
}

fn assert_holds(model: &Model) -> Report {
    let report = explore(model);
    if let Some(violation) = &report.violation {
        panic!(
            "{:?} violated:\n{}",
            violation.property,
            violation.trace.join("\n")
        );
    }
    assert!(report.finished > 0, "no run finished");
    report
}

const ONE_OF_EACH: Faults = Faults {
    losses: 1,
    duplicates: 1,
    late: 1,
    crashes: 1,
};

/// Two vehicles, simultaneous, one tick apart, or one arriving while the other crosses; the
/// later one ranking first by task priority (so that the priority rules and strong
/// cooperation decide differently); every kind of fault in one run.
#[test]
fn two_vehicles_stay_apart_and_cross_with_every_fault_peer_policies() {
    for policy in [PolicyKind::PriorityRules, PolicyKind::StrongCooperation] {
        let mut model = Model::new(2, policy, ONE_OF_EACH);
        model.arrivals = vec![0, 1, 4];
        model.priorities = vec![0, 1];
        assert_holds(&model);
    }
}

/// The same under the supervisor policy (three stations), simultaneous or one tick apart.
#[test]
fn two_vehicles_stay_apart_and_cross_with_every_fault_supervisor() {
    let mut model = Model::new(2, PolicyKind::Supervisor, ONE_OF_EACH);
    model.priorities = vec![0, 1];
    assert_holds(&model);
}

/// Three vehicles, each arriving at tick 0 or 1, the second ranking first: each kind of fault alone, then a loss
/// together with a crash, and a loss together with a late copy.
fn three_vehicles(policy: PolicyKind) {
    let none = Faults::NONE;
    let budgets = [
        Faults { losses: 1, ..none },
        Faults {
            duplicates: 1,
            ..none
        },
        Faults { late: 1, ..none },
        Faults { crashes: 1, ..none },
        Faults {
            losses: 1,
            crashes: 1,
            ..none
        },
        Faults {
            losses: 1,
            late: 1,
            ..none
        },
    ];
    for budget in budgets {
        let mut model = Model::new(3, policy, budget);
        // Station 2 ranks first by priority; strong cooperation ignores it.
        model.priorities = vec![0, 1, 0];
        assert_holds(&model);
    }
}

#[test]
fn three_vehicles_stay_apart_and_cross_priority_rules() {
    three_vehicles(PolicyKind::PriorityRules);
}

#[test]
fn three_vehicles_stay_apart_and_cross_strong_cooperation() {
    three_vehicles(PolicyKind::StrongCooperation);
}

#[test]
fn three_vehicles_stay_apart_and_cross_supervisor() {
    three_vehicles(PolicyKind::Supervisor);
}

/// Two vehicles under the priority rules arriving together: the tight case of the listen
/// window.
fn simultaneous_pair(budget: Faults) -> Model {
    let mut model = Model::new(2, PolicyKind::PriorityRules, budget);
    model.arrivals = vec![0];
    model
}

fn losses(losses: u8) -> Faults {
    Faults {
        losses,
        ..Faults::NONE
    }
}

/// Any three lost copies leave each vehicle hearing the other in time (docs/protocol.md,
/// case 2).
#[test]
fn three_losses_never_hide_a_contender() {
    assert_holds(&simultaneous_pair(losses(3)));
}

/// The documented limit, found by the search: losing each vehicle's first two REQUESTs to
/// the other hides them from each other, and both enter. That the search finds it shows it
/// can fail.
#[test]
fn four_losses_can_hide_a_contender() {
    let report = explore(&simultaneous_pair(losses(4)));
    let violation = report.violation.expect("four losses hide a contender");
    assert_eq!(
        violation.property,
        Property::Safety,
        "{}",
        violation.trace.join("\n")
    );
}

/// Mutations of the parameters that the search must catch.
#[test]
fn without_a_listen_window_two_vehicles_enter_together() {
    let mut model = simultaneous_pair(Faults::NONE);
    model.config.listen_window = Duration::ZERO;
    let violation = explore(&model)
        .violation
        .expect("no listen window: both granted");
    assert_eq!(violation.property, Property::Safety);
}

const ONE_CRASH: Faults = Faults {
    crashes: 1,
    ..Faults::NONE
};

#[test]
fn with_a_lease_beyond_the_horizon_a_crashed_holder_blocks_the_others() {
    let mut model = simultaneous_pair(ONE_CRASH);
    model.config.lease = Duration::from_secs(60);
    let violation = explore(&model)
        .violation
        .expect("the crashed holder's claim never lapses");
    assert_eq!(violation.property, Property::Progress);
}

/// With no one else on the site, a survivor cannot tell a crashed holder from its own
/// deafness, and waits: fail-safe, and a progress violation that the search must find.
#[test]
fn with_no_one_else_heard_a_crashed_holder_blocks_the_others() {
    let mut model = simultaneous_pair(ONE_CRASH);
    model.bystander = false;
    let violation = explore(&model)
        .violation
        .expect("the crashed holder's claim never lapses");
    assert_eq!(violation.property, Property::Progress);
}

/// Vehicles that start deaf: each one's links come up before the first tick, at tick 3 or
/// at tick 12 (after the others have heard the site for a lease and may be granted).
fn deaf_starts(vehicles: usize, policy: PolicyKind, budget: Faults) -> Model {
    let mut model = Model::new(vehicles, policy, budget);
    model.links_up = vec![0, 3, 12];
    model
}

/// Under the priority rules; strong cooperation is the same search up to renaming the
/// vehicles (the equal counts of the peer tests above).
#[test]
fn vehicles_that_start_deaf_stay_apart_and_cross_with_every_fault() {
    let mut model = deaf_starts(2, PolicyKind::PriorityRules, ONE_OF_EACH);
    model.priorities = vec![0, 1];
    assert_holds(&model);
}

#[test]
fn three_vehicles_one_deaf_or_late_stay_apart_and_cross() {
    let mut model = deaf_starts(3, PolicyKind::PriorityRules, losses(1));
    model.arrivals = vec![0];
    model.priorities = vec![0, 1, 0];
    assert_holds(&model);
}

#[test]
fn vehicles_and_a_supervisor_that_start_deaf_stay_apart_and_cross() {
    let mut model = deaf_starts(2, PolicyKind::Supervisor, losses(1));
    model.priorities = vec![0, 1];
    assert_holds(&model);
}

/// Without the rule, a vehicle that cannot hear yet takes the silence for consent: the
/// search finds it inside together with one that could hear. (Links that come up by the
/// end of the listen window, tick 3, are caught by the re-listen after a silence.)
#[test]
fn without_hearing_the_site_a_deaf_vehicle_enters_with_another() {
    let mut model = simultaneous_pair(Faults::NONE);
    model.links_up = vec![0, 5];
    model.config.hearing = None;
    let violation = explore(&model)
        .violation
        .expect("the deaf vehicle goes at once");
    assert_eq!(violation.property, Property::Safety);
}

/// A vehicle alone on the site, hearing no one ever, goes after `alone_after` (10 s, 100
/// ticks); without it, it waits for ever, a progress violation the search must find.
#[test]
fn a_vehicle_alone_crosses_after_alone_after_and_not_without_it() {
    let mut model = Model::new(1, PolicyKind::PriorityRules, Faults::NONE);
    model.bystander = false;
    model.horizon = 150;
    let report = assert_holds(&model);
    assert!(report.last_tick > 100, "alone after 100 ticks: {report:?}");
    model.config.alone_after = None;
    let violation = explore(&model).violation.expect("it waits for ever");
    assert_eq!(violation.property, Property::Progress);
}

/// Vehicles that hear only each other (no bystander, no fault) still cross.
#[test]
fn vehicles_that_hear_only_each_other_cross() {
    let mut model = Model::new(2, PolicyKind::PriorityRules, Faults::NONE);
    model.bystander = false;
    assert_holds(&model);
}
