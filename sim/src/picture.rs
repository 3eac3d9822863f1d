//! A picture of a run that a person understands at a glance: the aisles, the conflict
//! zones, each robot's trajectory in its group's colour, where robots stopped, and where
//! something went wrong.

use std::fmt::Write;

use nalgebra::Point2;

use crate::world::map::Map;

/// What happened in a run, to draw over the map.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Picture {
    /// The title above the map.
    pub title: String,
    /// Each robot's positions over time, with the index of its group (its colour).
    pub trajectories: Vec<(usize, Vec<Point2<f64>>)>,
    /// Where robots came to a halt.
    pub stops: Vec<Point2<f64>>,
    /// Where two robots were inside one conflict zone with conflicting maneuvers, or
    /// bodies touched.
    pub incidents: Vec<Point2<f64>>,
    /// Goods in the aisles: centre and radius.
    pub goods: Vec<(Point2<f64>, f64)>,
    /// Where pedestrians walk to and fro.
    pub walks: Vec<(Point2<f64>, Point2<f64>)>,
    /// Where robots raised alerts for goods they could not pass.
    pub alerts: Vec<Point2<f64>>,
    /// Shelves: their corners with the least and the greatest x and y.
    pub shelves: Vec<(Point2<f64>, Point2<f64>)>,
    /// Ceiling cameras: where each hangs and how far it sees.
    pub cameras: Vec<(Point2<f64>, f64)>,
}

/// Colours of robot groups, in order (the paper's red, blue and yellow first).
const GROUP_COLOURS: [&str; 6] = [
    "#d62728", "#1f77b4", "#e6b800", "#2ca02c", "#9467bd", "#8c564b",
];
/// Pixels per metre.
const SCALE: f64 = 20.0;
/// Room around the map, m.
const MARGIN: f64 = 2.0;

/// The SVG document of `picture` over `map`.
pub fn render(map: &Map, picture: &Picture) -> String {
    let (min, max) = bounds(map, picture);
    let width = (max.x - min.x + 2.0 * MARGIN) * SCALE;
    let height = (max.y - min.y + 2.0 * MARGIN) * SCALE + 72.0;
    // Site y grows upwards, SVG y downwards.
    let at = |point: Point2<f64>| {
        (
            (point.x - min.x + MARGIN) * SCALE,
            (max.y - point.y + MARGIN) * SCALE + 30.0,
        )
    };
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"#
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        svg,
        r#"<text x="10" y="20" font-size="14">{}</text>"#,
        escape(&picture.title)
    );
    // Each lane as a band of its width where robots drive it; a two-way aisle is two.
    for (index, lane) in map.lanes().iter().enumerate() {
        let (from, to) = map.lane_ends(crate::world::map::LaneId(index));
        let ((x1, y1), (x2, y2)) = (at(from), at(to));
        let _ = writeln!(
            svg,
            r##"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="#dcdcdc" stroke-width="{:.1}" stroke-linecap="square"/>"##,
            lane.width * SCALE
        );
    }
    for &(low, high) in &picture.shelves {
        let ((x, y), (x2, y2)) = (
            at(Point2::new(low.x, high.y)),
            at(Point2::new(high.x, low.y)),
        );
        let _ = writeln!(
            svg,
            r##"<rect x="{x:.1}" y="{y:.1}" width="{:.1}" height="{:.1}" fill="#8a8a8a"/>"##,
            x2 - x,
            y2 - y
        );
    }
    for &(centre, range) in &picture.cameras {
        let (x, y) = at(centre);
        let _ = writeln!(
            svg,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="#9467bd" fill-opacity="0.06" stroke="#9467bd" stroke-dasharray="6 4"/>"##,
            range * SCALE
        );
    }
    for intersection in map.intersections() {
        let (x, y) = at(map.waypoint(intersection.node));
        let side = 2.0 * intersection.radius * SCALE;
        let _ = writeln!(
            svg,
            r##"<rect x="{:.1}" y="{:.1}" width="{side:.1}" height="{side:.1}" fill="#fff2cc" stroke="#b39b00" stroke-dasharray="4 3"/>"##,
            x - side / 2.0,
            y - side / 2.0,
        );
    }
    for (group, points) in &picture.trajectories {
        let colour = GROUP_COLOURS[group % GROUP_COLOURS.len()];
        let mut line = String::new();
        for &point in points {
            let (x, y) = at(point);
            let _ = write!(line, "{x:.1},{y:.1} ");
        }
        let _ = writeln!(
            svg,
            r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="2" stroke-opacity="0.8"/>"#,
            line.trim_end()
        );
    }
    for &(from, to) in &picture.walks {
        let ((x1, y1), (x2, y2)) = (at(from), at(to));
        let _ = writeln!(
            svg,
            r##"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="#2ca02c" stroke-width="6" stroke-dasharray="2 6" stroke-opacity="0.7"/>"##
        );
    }
    for &(centre, radius) in &picture.goods {
        let (x, y) = at(centre);
        let _ = writeln!(
            svg,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="#7f4f24"/>"##,
            radius * SCALE
        );
    }
    for &alert in &picture.alerts {
        let (x, y) = at(alert);
        let _ = writeln!(
            svg,
            r##"<path d="M{x:.1},{:.1} l8,14 h-16 z" fill="#ff7f0e" stroke="#000000" stroke-width="1"/>"##,
            y - 22.0
        );
    }
    for &stop in &picture.stops {
        let (x, y) = at(stop);
        let _ = writeln!(
            svg,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="4" fill="none" stroke="#404040" stroke-width="1.5"/>"##
        );
    }
    for &incident in &picture.incidents {
        let (x, y) = at(incident);
        let _ = writeln!(
            svg,
            r##"<path d="M{:.1},{:.1} l12,12 m0,-12 l-12,12" stroke="#ff0000" stroke-width="3"/>"##,
            x - 6.0,
            y - 6.0
        );
    }
    // Short lines, so that the legend fits the canvas of a small map too.
    let legend = [
        "lines: trajectories by group · circles: stops · red crosses: incidents",
        "dashed squares: conflict zones · brown discs: goods",
        "orange triangles: alerts for goods that block a lane · green dots: pedestrian walks",
        "grey boxes: shelves, which sensors do not see through · purple circle: a camera's view",
    ];
    for (line, text) in legend.iter().enumerate() {
        let y = height - 50.0 + 14.0 * line as f64;
        let _ = writeln!(
            svg,
            r##"<text x="10" y="{y:.0}" font-size="11" fill="#404040">{text}</text>"##
        );
    }
    svg.push_str("</svg>\n");
    svg
}

fn bounds(map: &Map, picture: &Picture) -> (Point2<f64>, Point2<f64>) {
    let points = map
        .waypoints()
        .iter()
        .chain(picture.trajectories.iter().flat_map(|(_, points)| points))
        .chain(picture.goods.iter().map(|(centre, _)| centre))
        .chain(picture.walks.iter().flat_map(|(from, to)| [from, to]));
    let mut min = Point2::new(f64::INFINITY, f64::INFINITY);
    let mut max = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for point in points {
        min = Point2::new(min.x.min(point.x), min.y.min(point.y));
        max = Point2::new(max.x.max(point.x), max.y.max(point.y));
    }
    if !min.x.is_finite() {
        return (Point2::origin(), Point2::origin());
    }
    (min, max)
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;
    use coop::ids::IntersectionId;

    #[test]
    fn the_picture_draws_every_part_inside_its_canvas() {
        let map = Map::crossroads(IntersectionId(1), 10.0, 1.5, 2.0).unwrap();
        let picture = Picture {
            title: "crossroads <priority>".to_owned(),
            trajectories: vec![
                (0, vec![Point2::new(10.0, 1.0), Point2::new(-10.0, 1.0)]),
                (1, vec![Point2::new(1.0, 10.0), Point2::new(1.0, -10.0)]),
            ],
            stops: vec![Point2::new(2.0, 1.0)],
            incidents: vec![Point2::new(0.0, 0.0)],
            goods: vec![(Point2::new(5.0, -1.0), 0.4)],
            walks: vec![(Point2::new(6.0, -3.0), Point2::new(6.0, 3.0))],
            alerts: vec![Point2::new(5.0, -1.0)],
            shelves: vec![(Point2::new(2.0, 2.0), Point2::new(8.0, 8.0))],
            cameras: vec![(Point2::origin(), 6.0)],
        };
        let svg = render(&map, &picture);
        assert!(svg.starts_with("<svg ") && svg.ends_with("</svg>\n"));
        assert_eq!(svg.matches("<polyline ").count(), 2);
        assert!(svg.contains(GROUP_COLOURS[0]) && svg.contains(GROUP_COLOURS[1]));
        assert_eq!(svg.matches(r#"r="4""#).count(), 1, "one stop");
        assert_eq!(svg.matches("<path ").count(), 2, "one incident, one alert");
        assert_eq!(svg.matches("#7f4f24").count(), 1, "one goods");
        assert_eq!(svg.matches("#8a8a8a").count(), 1, "one shelf");
        // A shelf 6 m a side at 20 px/m, its top-left corner at (2, 8) on the site.
        assert!(
            svg.contains(r#"x="280.0" y="110.0" width="120.0" height="120.0""#),
            "{svg}"
        );
        assert_eq!(svg.matches(r#"r="120.0""#).count(), 1, "the camera's range");
        assert_eq!(svg.matches("<line ").count(), 9, "lanes and a walk");
        assert!(
            svg.contains("crossroads &lt;priority&gt;"),
            "the title is escaped"
        );
        // 20 m of map and 2 m margins each side at 20 px/m.
        assert!(svg.contains(r#"width="480""#), "{}", &svg[..200]);
        // Every coordinate drawn lies on the canvas.
        let numbers = svg
            .split(['"', ' ', ','])
            .filter_map(|word| word.parse::<f64>().ok());
        assert!(numbers.clone().all(|n| (-20.0..=600.0).contains(&n)));
    }
}
