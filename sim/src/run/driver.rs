//! A robot's driver: what the robot does each step with what its sensors see and its
//! station tells it. It asks for every intersection on its path and holds at the stop
//! line until granted; slows near alerts and stops for a pedestrian stepping in front;
//! swerves round goods when its lane leaves room, and otherwise raises an alert, turns
//! back and plans round the lane, as robots told of the alert do.

use coop::codes::CauseCode;

use coop::codes::ObjectClass;

use crate::world::map::{LaneId, Map, NodeId, Route};
use crate::world::mission::Progress;
use crate::world::path::{Crossing, Path};
use crate::world::sensors::{Body, Nearby, free_distance, nearest_ahead};
use crate::world::{Command, FOLLOWING_GAP, RADAR_RANGE, Robot};
use coop::codes::SubCauseCode;
use coop::ids::{IntersectionId, TaskPriority, TrackId, Urgency};
use coop::services::cp::Detection;
use coop::services::den::{EventChange, EventReport};
use coop::services::lookout::LookoutConfig;
use coop::services::negotiation::{CrossingRequest, NegotiationEvent, Status};
use coop::services::{Advice, Clearance, ServiceEvent, Services};
use coop::units::{Distance, Eta, InformationQuality, ValidityDuration};
use nalgebra::Point2;

use super::fleet::Fleet;
use super::{RunReport, SimPolicy, position};

/// How far before its stop line a robot asks to cross, m.
pub(super) const REQUEST_DISTANCE: f64 = 4.0;
/// Below this speed a robot stands still, m/s.
pub(super) const STILL: f64 = 0.05;
/// The speed near an alert, m/s.
pub(super) const SLOW_SPEED: f64 = 0.5;
/// The room a robot leaves between itself and goods it passes, m.
const PASS_MARGIN: f64 = 0.15;
/// How long a robot takes, along its path, to swerve aside or back, m.
const SWERVE: f64 = 1.5;
/// Room a robot that turns back wants before the stop line behind it, m.
const TURN_ROOM: f64 = 0.5;
/// How long an obstacle alert stays valid: goods stay until someone moves them, s.
const OBSTACLE_VALIDITY: u32 = 600;

/// What every driver works with in one step of the world.
pub(super) struct Step<'a, F> {
    pub(super) map: &'a Map,
    /// The goods among the bodies, as at the start of the step: what the radar sees
    /// standing that is not a robot.
    pub(super) goods: &'a [Body],
    /// The robots among them, filed by where they are.
    pub(super) robots: &'a Nearby<'a>,
    pub(super) policy: SimPolicy,
    /// The step's length, s.
    pub(super) dt: f64,
    pub(super) fleet: &'a mut F,
    pub(super) report: &'a mut RunReport,
}

/// One robot's driver.
#[derive(Debug)]
pub(super) struct Driver {
    /// Its station on the bus.
    pub(super) station: usize,
    /// Its mission.
    pub(super) progress: Progress,
    /// The next crossing of its path.
    pub(super) crossing: usize,
    /// The crossing whose conflict zone it is in, if any.
    pub(super) inside: Option<Crossing>,
    /// Nothing more to do (mission over, or no goal it can reach).
    pub(super) done: bool,
    /// Since when it stands still.
    pub(super) still_since: Option<f64>,
    /// Time waited at each crossing so far.
    pub(super) waits: Vec<f64>,
    /// Time waited at the crossing ahead.
    pub(super) wait: f64,
    /// What its station advises.
    advice: Advice,
    /// Lanes it knows are blocked: seen itself or told by an alert.
    blocked: Vec<LaneId>,
    /// A lane ahead became blocked: plan again when safe.
    replan: bool,
    /// Goods it has dealt with on its current path (passed or found blocking).
    handled: Vec<TrackId>,
    /// Goods it raised an alert for.
    reported: Vec<TrackId>,
    /// How long it has held a grant it cannot use (a robot waiting ahead of it), s.
    blocked_grant: f64,
    /// The urgency of its request: it grows while the robot waits at the line.
    urgency: u8,
    /// How long it has waited at the line since it last asked, s.
    waited: f64,
    /// It told its station it can no longer stop before the zone ahead.
    committed: bool,
    /// When it sets off, s into the run: robots of one shift do not all start at once.
    start_after: f64,
}

/// How long a robot waits at its stop line before it asks again, more urgently, s.
const URGENCY_STEP: f64 = 5.0;

/// How fast a granted robot may drive in the last `APPROACH_DISTANCE` before its zone, m/s.
const APPROACH_SPEED: f64 = 1.0;
const APPROACH_DISTANCE: f64 = 3.0;

/// A robot whose centre cannot stop this far before its conflict zone is committed, m.
const ZONE_MARGIN: f64 = 0.05;

/// How long a robot keeps a grant it cannot use before it gives it back, s.
const GRANT_PATIENCE: f64 = 1.0;
/// The same at the head of its queue, standing for another reason (the guard holding it
/// while the zone clears, goods in its way), s.
const STALLED_GRANT_PATIENCE: f64 = 5.0;

impl Driver {
    pub(super) fn new(station: usize, progress: Progress, start_after: f64) -> Self {
        Self {
            station,
            progress,
            crossing: 0,
            inside: None,
            done: false,
            // Robots start at rest: that is not a halt.
            still_since: Some(0.0),
            waits: Vec::new(),
            wait: 0.0,
            advice: Advice::Proceed,
            blocked: Vec::new(),
            replan: false,
            handled: Vec::new(),
            reported: Vec::new(),
            blocked_grant: 0.0,
            urgency: 0,
            waited: 0.0,
            committed: false,
            start_after,
        }
    }

    /// Whether it is still to set off at `t`, s into the run.
    pub(super) fn waits_to_start(&self, t: f64) -> bool {
        t < self.start_after
    }

    /// The intersections of the crossing it is at or coming to, and of the one after:
    /// those whose negotiations it takes part in now.
    pub(super) fn intersections_ahead(&self, robot: &Robot) -> Vec<IntersectionId> {
        let mut ahead: Vec<IntersectionId> = robot
            .path
            .crossings()
            .iter()
            .skip(self.crossing)
            .take(2)
            .map(|crossing| crossing.maneuver.id_intersection)
            .collect();
        ahead.dedup();
        ahead
    }

    /// Takes in what its station told it since the last step; returns how many grants the
    /// watchdog took back.
    pub(super) fn listen(&mut self, map: &Map, events: Vec<ServiceEvent>) -> u64 {
        let mut revoked = 0;
        for event in events {
            if let ServiceEvent::Negotiation(negotiation) = &event {
                tracing::trace!(station = self.station, ?negotiation);
            }
            match event {
                ServiceEvent::Negotiation(NegotiationEvent::Revoked { .. }) => revoked += 1,
                ServiceEvent::Advice(advice) => self.advice = advice,
                ServiceEvent::Alert(alert)
                    if alert.denm.situation_container.cause_code == CauseCode::Obstacle
                        && matches!(
                            alert.change,
                            EventChange::Triggered | EventChange::Updated
                        ) =>
                {
                    let at = alert.denm.management_container.event_position.point();
                    if let Some((lane, _)) = map.lane_holding(at) {
                        self.block(lane);
                    }
                }
                _ => {}
            }
        }
        revoked
    }

    fn block(&mut self, lane: LaneId) {
        if !self.blocked.contains(&lane) {
            self.blocked.push(lane);
            self.replan = true;
        }
    }

    /// The path to the current goal from `start`, round the blocked lanes; goals it cannot
    /// reach, or stands at, are skipped (the unreachable counted in `report`). `None` when
    /// no goal can be reached, or the mission is over.
    pub(super) fn plan(&mut self, map: &Map, start: Start, report: &mut RunReport) -> Option<Path> {
        for _ in 0..self.progress.goals() {
            let goal = self.progress.goal()?;
            let (node, first) = match start {
                Start::At(node, ..) => (node, None),
                Start::Joining(_, lane) | Start::TurningBack(_, _, lane) => {
                    (map.lane(lane).to, Some(lane))
                }
            };
            // Driving on from where it arrived, it turns round only inside an
            // intersection, under a grant; where the aisle leads nowhere else, it turns
            // round where it stands.
            let on = match start {
                Start::At(_, _, Some(arrived)) => {
                    map.route_avoiding(node, goal, &self.blocked, Some(arrived))
                }
                _ => None,
            };
            match on.or_else(|| map.route_avoiding(node, goal, &self.blocked, first)) {
                Some(route) if route.lanes.is_empty() && first.is_none() => {}
                Some(route) => {
                    let lanes: Vec<LaneId> = first.into_iter().chain(route.lanes).collect();
                    let route = Route {
                        length: route.length,
                        lanes,
                    };
                    return Some(match start {
                        Start::At(node, None, _) => Path::new(map, node, &route),
                        Start::At(_, Some(point), _) | Start::Joining(point, _) => {
                            Path::joining(map, point, &route)
                        }
                        Start::TurningBack(point, towards, _) => {
                            Path::joining_towards(map, point, towards, &route)
                        }
                    });
                }
                None => report.tasks_skipped += 1,
            }
            self.progress.skip();
        }
        None
    }

    /// Plans again from where the robot is if a lane ahead became blocked, once it is
    /// between crossings (not asking, not inside): the new path may turn elsewhere.
    pub(super) fn replan_if_needed(&mut self, robot: &mut Robot, step: &mut Step<'_, impl Fleet>) {
        if !self.replan
            || self.inside.is_some()
            || step.fleet.crossing_status(self.station) != Status::Idle
        {
            return;
        }
        let along = robot.motion.along;
        let here = robot.path.pose(along).0;
        // Swerving round goods, a plan from here would cut back into them: later.
        let passing = step
            .goods
            .iter()
            .any(|goods| (goods.position - here).norm() < robot.radius + goods.radius + SWERVE);
        if passing {
            return;
        }
        self.replan = false;
        let Some(leg) = robot.path.leg_at(along).copied() else {
            return;
        };
        let ahead = robot.path.legs().iter().filter(|l| l.start > leg.start);
        if !ahead.clone().any(|l| self.blocked.contains(&l.lane)) {
            return;
        }
        match self.plan(step.map, Start::Joining(here, leg.lane), step.report) {
            Some(path) => {
                tracing::debug!(station = self.station, ?here, from = ?leg.lane, legs = ?path.legs(), crossings = ?path.crossings(), "plans round a blocked lane");
                self.follow(robot, path);
            }
            None => self.done = true,
        }
    }

    /// Drives `path` from its start, which is where the robot is.
    pub(super) fn follow(&mut self, robot: &mut Robot, path: Path) {
        robot.path = path;
        robot.motion.along = 0.0;
        self.crossing = 0;
        // Goods passed or avoided on the old path are looked at again on the new one.
        self.handled.clear();
    }

    /// Deals with goods the radar sees ahead: swerves if the lane leaves room; otherwise
    /// raises an alert (once), marks the lane blocked, and turns back when it stands
    /// before them in that lane and the other half of the aisle is clear.
    pub(super) fn mind_goods(&mut self, robot: &mut Robot, step: &mut Step<'_, impl Fleet>) {
        let (map, report) = (step.map, &mut *step.report);
        let along = robot.motion.along;
        let Some((_, body)) =
            nearest_ahead(&robot.path, along, robot.radius, step.goods, RADAR_RANGE)
        else {
            return;
        };
        let reach = along + RADAR_RANGE + body.radius;
        let at = robot
            .path
            .project(body.position, along, reach)
            .map(|(at, _)| at);
        let goods_lane = at.and_then(|at| robot.path.leg_at(at)).map(|leg| leg.lane);
        if !self.handled.contains(&body.track_id) {
            self.handled.push(body.track_id);
            if let Some(path) = swerve(map, robot, &body) {
                tracing::debug!(
                    station = self.station,
                    goods = body.track_id.0,
                    "swerves round goods"
                );
                robot.path = path;
                report.goods_passed += 1;
                return;
            }
            if let Some(lane) = goods_lane {
                self.block(lane);
            }
            if !self.reported.contains(&body.track_id)
                && let Some(alert) = obstacle_report(robot, &body)
            {
                self.reported.push(body.track_id);
                step.fleet
                    .input(self.station, |core, now| core.trigger_event(now, alert));
                report.obstacle_alerts += 1;
            }
        }
        let own_lane = robot.path.leg_at(along).map(|leg| leg.lane);
        let stuck = goods_lane.is_some_and(|lane| self.blocked.contains(&lane))
            && goods_lane == own_lane
            && robot.motion.speed < STILL
            && self.inside.is_none();
        // On a one-way lane it can only wait.
        let (true, Some(lane)) = (stuck, own_lane) else {
            return;
        };
        let Some(reverse) = map.reverse(lane) else {
            return;
        };
        // Back and across, clear of the goods: as far back as leaves room to stop before
        // the intersection behind, if there is one.
        let (here, heading) = robot.path.pose(along);
        let facing = nalgebra::Vector2::new(heading.cos(), heading.sin());
        let roomy = |path: &Path| {
            let first = path.legs().first().map_or(0.0, |leg| leg.start);
            path.crossings()
                .first()
                .is_none_or(|c| c.stop_line - first >= TURN_ROOM)
        };
        // Nor across other goods the radar sees in the other lane: crossing over next to
        // them, it would stand there for good. Then it looks further back, and ahead,
        // past them.
        let goods = step.goods;
        let clear = |path: &Path| {
            let reach = path.legs().first().map_or(0.0, |leg| leg.start) + SWERVE;
            free_distance(path, 0.0, robot.radius, goods, reach).is_none()
        };
        let mut path = None;
        for back in [SWERVE, SWERVE / 2.0, 0.0] {
            let behind = here - facing * back;
            let candidate = self.plan(map, Start::TurningBack(here, behind, reverse), report);
            let done = candidate.as_ref().is_none_or(|p| roomy(p) || back == 0.0);
            path = candidate;
            if done {
                break;
            }
        }
        if path.as_ref().is_some_and(|p| !clear(p)) {
            for back in [
                SWERVE,
                SWERVE / 2.0,
                0.0,
                2.0 * SWERVE,
                3.0 * SWERVE,
                -SWERVE,
                -2.0 * SWERVE,
            ] {
                let behind = here - facing * back;
                let candidate = self.plan(map, Start::TurningBack(here, behind, reverse), report);
                if candidate.as_ref().is_some_and(|p| roomy(p) && clear(p)) {
                    path = candidate;
                    break;
                }
            }
        }
        let Some(path) = path else {
            self.done = true;
            return;
        };
        // A request for the crossing ahead is for a way it will not take now.
        if step.fleet.crossing_status(self.station) != Status::Idle {
            let _ = step
                .fleet
                .input(self.station, |core, now| core.cancel_crossing(now));
        }
        self.replan = false;
        tracing::debug!(station = self.station, ?here, start = ?path.pose(0.0), "turns back");
        self.follow(robot, path);
        report.turned_back += 1;
    }

    /// What the robot does this step at the next crossing of its path, and for the
    /// station's advice.
    pub(super) fn drive(
        &mut self,
        robot: &Robot,
        seen: &[Detection],
        priority: u8,
        step: &mut Step<'_, impl Fleet>,
    ) -> Command {
        let mut command = self.cross(robot, priority, step);
        // Crossing over to the other lane (turning round), slowly, so that it can stop
        // short of that lane for as long as it has not reached it: it goes on only while
        // no robot is near where it joins the lane, nor coming up the lane.
        let along = robot.motion.along;
        if let Some(leg) = robot.path.legs().first()
            && along < leg.start
            && leg.start > HOP
        {
            command.speed_cap = Some(command.speed_cap.map_or(SLOW_SPEED, |c| c.min(SLOW_SPEED)));
            let width = step.map.lane(leg.lane).width;
            let reach = width / 2.0 + robot.radius + STOPPING_AT_SLOW;
            if leg.start - along > reach && !landing_clear(&robot.path, robot, step.robots, width) {
                command.hold_at = Some(along);
                tracing::trace!(station = self.station, landing = ?robot.path.pose(leg.start).0, "waits to cross over");
            }
        }
        if tracing::enabled!(tracing::Level::TRACE)
            && let Some(hazard) = step.fleet.look(self.station, Services::hazard)
        {
            tracing::trace!(
                station = self.station,
                ?hazard,
                "told of a hazard on its way"
            );
        }
        match self.advice {
            Advice::Proceed => {}
            Advice::Slow => command.speed_cap = Some(SLOW_SPEED),
            Advice::Stop => {
                // Robots and goods are the radar's: it keeps the gap and the way. A person
                // at risk who is walking in front may step into the way: stop.
                let heading = robot.path.pose(robot.motion.along).1;
                let facing = nalgebra::Vector2::new(heading.cos(), heading.sin());
                let stepping_in = step.fleet.look(self.station, |core| {
                    core.cp().risks().any(|(track, sub_cause)| {
                        sub_cause == SubCauseCode::InvolvingVulnerableUser
                            && seen.iter().any(|d| {
                                d.track_id == track
                                    && d.speed > STILL
                                    && d.offset.dot(&facing) > 0.0
                            })
                    })
                });
                let told = step
                    .fleet
                    .look(self.station, Services::hazard)
                    .filter(|hazard| hazard.advice == Advice::Stop);
                if stepping_in {
                    command.hold_at = Some(robot.motion.along);
                } else if let Some(hazard) = told {
                    // Told of something on its way within its stopping reach, before its
                    // sensors see it: it stops short of it on the service brake.
                    let speed = robot.motion.speed;
                    let short = (hazard.along - LookoutConfig::VEHICLE.margin)
                        .max(robot.limits.stopping_distance(speed));
                    let at = robot.motion.along + short;
                    command.hold_at = Some(command.hold_at.map_or(at, |hold| hold.min(at)));
                } else {
                    command.speed_cap = Some(SLOW_SPEED);
                }
            }
        }
        command
    }

    fn cross(&mut self, robot: &Robot, priority: u8, step: &mut Step<'_, impl Fleet>) -> Command {
        let (policy, dt, fleet) = (step.policy, step.dt, &mut *step.fleet);
        let along = robot.motion.along;
        let Some(&crossing) = robot.path.crossings().get(self.crossing) else {
            return Command::default();
        };
        // Standing still near or in the intersection is waiting for it, whatever the policy.
        if robot.motion.speed < STILL && along >= crossing.stop_line - REQUEST_DISTANCE {
            self.wait += dt;
        }
        if along >= crossing.zone_end {
            self.waits.push(std::mem::take(&mut self.wait));
            (self.urgency, self.waited) = (0, 0.0);
            if policy.negotiates() {
                let _ = fleet.input(self.station, |core, now| core.exited_intersection(now));
            }
            self.crossing += 1;
            self.inside = None;
            return Command::default();
        }
        if along >= crossing.zone_start && self.inside.is_none() {
            self.inside = Some(crossing);
            if policy.negotiates() {
                let entered = fleet.input(self.station, |core, now| core.entered_intersection(now));
                if entered.is_err() {
                    step.report.entered_without_grant += 1;
                }
            }
        }
        if !policy.negotiates() || self.inside.is_some() {
            return Command::default();
        }
        // Its station is idle between one crossing's CLEARED and the next request. It asks
        // at the head of its queue only: a grant behind a robot still waiting at the line
        // could not be used, and would hold that robot up (head-of-line deadlock).
        let idle = fleet.crossing_status(self.station) == Status::Idle;
        let (path, radius) = (&robot.path, robot.radius);
        let other = |b: &&Body| b.track_id != robot.track_id;
        let near = step.robots.ahead(path, along, radius, REQUEST_DISTANCE);
        let head = free_distance(
            path,
            along,
            radius,
            near.into_iter().filter(other),
            REQUEST_DISTANCE,
        )
        .is_none_or(|free| along + free + FOLLOWING_GAP >= crossing.stop_line);
        // Nor while a robot stands just past the zone, where it would have to stop: a robot
        // held inside the zone blocks everyone else's way (gridlock).
        let exit_room = 2.0 * radius + FOLLOWING_GAP;
        let span = crossing.zone_end - crossing.zone_start + exit_room;
        let near = step.robots.ahead(path, crossing.zone_start, radius, span);
        let standing = near.into_iter().filter(other).filter(|b| b.speed < STILL);
        let box_clear = free_distance(path, crossing.zone_start, radius, standing, span).is_none();
        if idle && head && box_clear && along >= crossing.stop_line - REQUEST_DISTANCE {
            let seconds = (crossing.stop_line - along).max(0.0) / robot.limits.max_speed;
            if let Ok(eta) = Eta::from_seconds(seconds).or_else(|_| Eta::new(0)) {
                let request = CrossingRequest {
                    maneuver: crossing.maneuver,
                    priority: TaskPriority(priority),
                    urgency: Urgency(self.urgency),
                    eta,
                };
                // Idle, so never `Busy`.
                let _ = fleet.input(self.station, |core, now| {
                    core.request_crossing(now, request)
                });
            }
        }
        let status = fleet.crossing_status(self.station);
        // A grant it cannot use holds up the robot ahead, which waits for it: give it
        // back and ask again at the head of the queue. At the head, something else keeps
        // it standing (goods at its landing, say): after a while, the others go first.
        if status == Status::Granted && !self.committed && robot.motion.speed < STILL {
            self.blocked_grant += dt;
            let patience = if head {
                STALLED_GRANT_PATIENCE
            } else {
                GRANT_PATIENCE
            };
            if self.blocked_grant >= patience {
                self.blocked_grant = 0.0;
                let _ = fleet.input(self.station, |core, now| core.cancel_crossing(now));
                step.report.grants_returned += 1;
            }
        } else {
            self.blocked_grant = 0.0;
        }
        // Waiting at the line while others keep coming: ask again, more urgently (the
        // rank counts urgency before the station id), so that no stream starves it.
        if status == Status::Waiting && robot.motion.speed < STILL {
            self.waited += dt;
            if self.waited >= URGENCY_STEP {
                self.waited = 0.0;
                self.urgency = self.urgency.saturating_add(1);
                let _ = fleet.input(self.station, |core, now| core.cancel_crossing(now));
                step.report.urgent_requests += 1;
            }
        }
        let status = fleet.crossing_status(self.station);
        // Committed once per grant (a grant given back and given again commits again).
        self.committed &= status == Status::Granted;
        // The last defence when loss hid a contender from the negotiation (case 2 of the
        // guarantee, docs/protocol.md): the station's guard holds a grant not yet committed
        // while the lidar sees the zone taken.
        if status == Status::Granted
            && matches!(
                fleet.look(self.station, Services::clearance),
                Clearance::Taken(_) | Clearance::Blind
            )
        {
            step.report.held_at_occupied_zone += 1;
            return Command {
                hold_at: Some(crossing.stop_line),
                speed_cap: None,
            };
        }
        // Past the point where it could still stop before the zone, the grant is kept: the
        // watchdog may take it back only before (docs/protocol.md, "Watchdog").
        let next_speed = robot.motion.speed + robot.limits.max_accel * dt;
        let reach = robot.limits.stopping_distance(next_speed) + next_speed * dt;
        if status == Status::Granted
            && !self.committed
            && along + reach >= crossing.zone_start - ZONE_MARGIN
        {
            fleet.input(self.station, |core, now| core.commit_crossing(now));
            self.committed = true;
        }
        if status == Status::Granted && crossing.zone_start - along < APPROACH_DISTANCE {
            // Slow enough near the zone to commit only once its lidar covers the other
            // approaches: what lets the check above see a robot racing in.
            return Command {
                hold_at: None,
                speed_cap: Some(APPROACH_SPEED),
            };
        }
        if matches!(status, Status::Granted | Status::Crossing) {
            return Command::default();
        }
        // Past the line (a grant taken back late), this brakes as hard as it can: the body
        // already reaches into the zone, so it must not roll on to the zone's edge.
        Command {
            hold_at: Some(crossing.stop_line),
            speed_cap: None,
        }
    }
}

/// Where a new path starts.
#[derive(Debug, Clone, Copy)]
pub(super) enum Start {
    /// At a waypoint: where the robot stands if it has driven there (a goal just reached,
    /// by the lane given), or on the route's first lane (the start of a run).
    At(NodeId, Option<Point2<f64>>, Option<LaneId>),
    /// From a point beside a lane, joining it (a new plan in mid-lane).
    Joining(Point2<f64>, LaneId),
    /// From a point, joining the reverse lane at its point nearest to the second point.
    TurningBack(Point2<f64>, Point2<f64>, LaneId),
}

/// The robot's path swerving round `goods`, if its lane leaves room on one side (the
/// smaller swerve if both do) and the swerve fits before the goods, on a straight stretch
/// clear of intersections.
fn swerve(map: &Map, robot: &Robot, goods: &Body) -> Option<Path> {
    let path = &robot.path;
    let along = robot.motion.along;
    let (at, _) = path.project(goods.position, along, along + RADAR_RANGE + goods.radius)?;
    let lane = map.lane(path.leg_at(at)?.lane);
    let across = path.lateral(goods.position, at);
    let clearance = robot.radius + goods.radius + PASS_MARGIN;
    let room = lane.width / 2.0 - robot.radius;
    let shift = [across + clearance, across - clearance]
        .into_iter()
        .filter(|shift| shift.abs() <= room)
        .min_by(|a, b| a.abs().total_cmp(&b.abs()))?;
    let (from, to) = (at - clearance, at + clearance);
    let start = (from - SWERVE).max(along);
    // Too close to swerve: it would brush the goods on the way out.
    if from - start < SWERVE / 3.0 {
        return None;
    }
    path.detour([start, from, to, to + SWERVE], shift).ok()
}

/// The alert a robot raises for goods it cannot pass: an obstacle where they are (`None`
/// only for distances beyond a DENM's range, which a site never has).
fn obstacle_report(robot: &Robot, goods: &Body) -> Option<EventReport> {
    let here = robot.path.pose(robot.motion.along).0;
    Some(EventReport {
        cause: CauseCode::Obstacle,
        sub_cause: SubCauseCode::Unavailable,
        position: position(goods.position),
        distance: Distance::from_metres((goods.position - here).norm()).ok()?,
        quality: InformationQuality::HIGHEST,
        validity: ValidityDuration::new(OBSTACLE_VALIDITY).ok()?,
    })
}

/// How far a robot at the slow speed needs to stop (0.5 m/s at 1 m/s²), m.
const STOPPING_AT_SLOW: f64 = 0.15;
/// A path that starts further than this from its first lane starts by crossing over, m.
const HOP: f64 = 0.1;
/// Room a robot wants ahead of the point where it joins the other lane (the radar keeps
/// the gap from there), m.
const LANDING_ROOM: f64 = FOLLOWING_GAP;
/// The same, behind the landing in that lane: a robot there may drive up while this one
/// crosses over (2.5 m from rest at 0.5 m/s² takes some 3 s), m.
const LANDING_ROOM_UPSTREAM: f64 = 6.0;

/// Whether the robot can go on crossing over to the first lane of `path` (of width
/// `width`): no robot in that lane near where it joins it, nor coming up the lane towards
/// it (which could reach the landing while it crosses over; standing robots facing along
/// the lane included, as they may start). Robots in other lanes, such as one waiting
/// behind it, do not count.
pub(super) fn landing_clear(path: &Path, robot: &Robot, robots: &Nearby<'_>, width: f64) -> bool {
    let Some(leg) = path.legs().first() else {
        return true;
    };
    let landing = path.pose(leg.start).0;
    let reach = LANDING_ROOM.max(LANDING_ROOM_UPSTREAM) + robots.largest_radius() + robot.radius;
    let bodies = robots.around(landing, reach);
    // Just past the vertex: the lane's heading, not the crossing-over's.
    let heading = path.pose((leg.start + 1e-3).min(leg.end)).1;
    let along_lane = nalgebra::Vector2::new(heading.cos(), heading.sin());
    let across_lane = nalgebra::Vector2::new(-heading.sin(), heading.cos());
    bodies.iter().all(|body| {
        let offset = body.position - landing;
        let in_lane = offset.dot(&across_lane).abs() < width / 2.0 + body.radius;
        let facing = nalgebra::Vector2::new(body.yaw.cos(), body.yaw.sin());
        // One upstream that faces across the lane is crossing over itself, out of it: it
        // will not come up the lane (two turning back past each other would otherwise
        // wait for each other for good).
        let coming = facing.dot(&along_lane) > core::f64::consts::FRAC_1_SQRT_2;
        let room = if offset.dot(&along_lane) < 0.0 && coming {
            LANDING_ROOM_UPSTREAM
        } else {
            LANDING_ROOM
        };
        body.track_id == robot.track_id
            || body.class != ObjectClass::Iav
            || !in_lane
            || offset.norm() >= room + body.radius + robot.radius
    })
}

/// The bodies of `class` among `bodies`.
pub(super) fn of_class(bodies: &[Body], class: ObjectClass) -> Vec<Body> {
    bodies
        .iter()
        .filter(|body| body.class == class)
        .copied()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::setup::empty_report;
    use super::*;
    use crate::scenario::grid;
    use crate::world::map::Lane;
    use crate::world::mission::Mission;

    fn driver_to(goal: NodeId) -> Driver {
        let mission = Mission {
            goals: vec![goal],
            repeat: false,
        };
        Driver::new(0, Progress::new(mission), 0.0)
    }

    #[test]
    fn a_robot_at_a_goal_in_mid_aisle_drives_on_and_turns_round_only_in_an_intersection() {
        let scenario = grid(5).unwrap();
        let map = &scenario.map;
        let mut report = empty_report(&scenario, SimPolicy::Priority, 1);
        // Robot 0 drives from the middle of its stretch to its goal, then back: the way
        // back starts behind it.
        let spec = &scenario.robots[0];
        let (start, goal) = (spec.start, spec.mission.goals[0]);
        let mut driver = driver_to(goal);
        let there = driver
            .plan(map, Start::At(start, None, None), &mut report)
            .unwrap();
        let arrived = there.legs().last().unwrap().lane;
        let here = there.pose(there.length()).0;
        driver = driver_to(start);
        let back = driver
            .plan(map, Start::At(goal, Some(here), Some(arrived)), &mut report)
            .unwrap();
        let first = map.lane(back.legs()[0].lane);
        assert_eq!(first.from, goal);
        assert_ne!(
            first.to,
            map.lane(arrived).from,
            "turned round in the aisle"
        );
        assert!(
            back.legs()[0].start < 1e-9,
            "no crossing over: {:?}",
            back.legs()[0]
        );
        // It comes back round by an intersection: through a U-turn or round a block.
        assert!(!back.crossings().is_empty());
        // Planned as at the start of a run, it would have turned round where it stood.
        let mut fresh = driver_to(start);
        let turned = fresh
            .plan(map, Start::At(goal, Some(here), None), &mut report)
            .unwrap();
        assert_eq!(map.lane(turned.legs()[0].lane).to, map.lane(arrived).from);
        assert_eq!(report.tasks_skipped, 0);
    }

    #[test]
    fn at_the_end_of_an_aisle_a_robot_turns_round_where_it_stands() {
        let waypoints = vec![Point2::new(0.0, 0.0), Point2::new(10.0, 0.0)];
        let lane = |from, to| Lane {
            from: NodeId(from),
            to: NodeId(to),
            width: 1.5,
        };
        let map = Map::new(waypoints, vec![lane(0, 1), lane(1, 0)], vec![]).unwrap();
        let scenario = grid(1).unwrap();
        let mut report = empty_report(&scenario, SimPolicy::Priority, 1);
        let mut driver = driver_to(NodeId(0));
        let here = Point2::new(10.0, -0.75);
        let back = driver
            .plan(
                &map,
                Start::At(NodeId(1), Some(here), Some(LaneId(0))),
                &mut report,
            )
            .unwrap();
        assert_eq!(back.legs()[0].lane, LaneId(1));
        assert_eq!(report.tasks_skipped, 0);
    }
}
