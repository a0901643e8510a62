//! A small SVG plot, drawn by frametree itself (no external program): paths in the plane and
//! frames as axis pairs, on a metric grid, y up.

use std::fmt::Write as _;

use frametree::Se2;

/// A path to draw.
pub struct Path<'a> {
    /// Its legend.
    pub label: &'a str,
    /// CSS colour.
    pub color: &'a str,
    /// The points, metres.
    pub points: &'a [(f64, f64)],
}

/// A frame to draw: its origin and axes.
pub struct Frame<'a> {
    /// Its name.
    pub name: &'a str,
    /// Its pose in the plot's frame.
    pub pose: Se2,
}

/// The start of a document: the XML declaration, the `<svg>` element, a white background and
/// the title centred at `title_x`.
fn document(
    width: f64,
    height: f64,
    font_size: u32,
    title_x: f64,
    title_y: u32,
    title_size: u32,
    title: &str,
) -> String {
    let mut svg = String::new();
    let _ = writeln!(svg, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="{font_size}">"#
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        svg,
        r#"<text x="{title_x}" y="{title_y}" text-anchor="middle" font-size="{title_size}">{}</text>"#,
        escape(title)
    );
    svg
}

/// Escapes text for XML.
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The SVG document: `title` on top; every path (with a marker where it starts and arrows
/// along it) and every frame (its x axis red, its y axis green) on a metric grid with its
/// coordinates in metres on both axes, scaled to fit with one scale for x and y; a legend
/// below.
pub fn plot(title: &str, paths: &[Path<'_>], frames: &[Frame<'_>]) -> String {
    // The plot area: a square of `side` pixels at (`left`, `top`).
    let (side, left, top, right) = (600.0, 64.0, 44.0, 24.0);
    let (width, height) = (left + side + right, top + side + 100.0);
    let points = paths
        .iter()
        .flat_map(|p| p.points.iter().copied())
        .chain(frames.iter().map(|f| (f.pose.x(), f.pose.y())));
    let bounds = |points: &mut dyn Iterator<Item = (f64, f64)>| {
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for (x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        if x0 > x1 { (-1.0, -1.0, 1.0, 1.0) } else { (x0, y0, x1, y1) }
    };
    let (x0, y0, x1, y1) = bounds(&mut points.clone());
    // The frames' axes are drawn span / 12 long: keep their tips inside too.
    let axis = (x1 - x0).max(y1 - y0).max(1e-3) * 1.15 / 12.0;
    let tips = frames.iter().flat_map(|f| {
        [(axis, 0.0), (0.0, axis)].map(|(x, y)| {
            let p = f.pose.transform_point(frametree::nalgebra::Point2::new(x, y));
            (p.x, p.y)
        })
    });
    let (x0, y0, x1, y1) = bounds(&mut points.chain(tips));
    let span = (x1 - x0).max(y1 - y0).max(1e-3) * 1.15;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let scale = side / span;
    let px = |x: f64| left + side / 2.0 + (x - cx) * scale;
    let py = |y: f64| top + side / 2.0 - (y - cy) * scale;

    let mut svg = document(width, height, 12, left + side / 2.0, 26, 15, title);
    let _ = writeln!(
        svg,
        r##"<rect x="{left}" y="{top}" width="{side}" height="{side}" fill="none" stroke="#999"/>"##
    );
    // About ten grid lines, at a round step: 1, 2 or 5 times a power of ten metres, each
    // labelled with its coordinate.
    let decade = 10f64.powf((span / 10.0).log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|k| k * decade)
        .find(|s| span / s <= 12.0)
        .unwrap_or(10.0 * decade);
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let ticks = |c: f64| {
        let first = ((c - span / 2.0) / step).ceil() as i64;
        let last = ((c + span / 2.0) / step).floor() as i64;
        (first..=last).map(move |k| k as f64 * step)
    };
    for g in ticks(cx) {
        let x = px(g);
        let _ = writeln!(
            svg,
            r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{}" stroke="#eee"/>"##,
            top + side
        );
        let _ = writeln!(
            svg,
            r##"<text x="{x:.1}" y="{}" text-anchor="middle" fill="#555">{}</text>"##,
            top + side + 16.0,
            tick_label(g, decimals)
        );
    }
    for g in ticks(cy) {
        let y = py(g);
        let _ = writeln!(
            svg,
            r##"<line x1="{left}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#eee"/>"##,
            left + side
        );
        let _ = writeln!(
            svg,
            r##"<text x="{}" y="{:.1}" text-anchor="end" fill="#555">{}</text>"##,
            left - 6.0,
            y + 4.0,
            tick_label(g, decimals)
        );
    }
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="middle">x (m)</text>"#,
        left + side / 2.0,
        top + side + 36.0
    );
    // Above the y ticks, upright: a rotated label is dropped by some renderers (ImageMagick's).
    let _ = writeln!(svg, r#"<text x="{}" y="{}" text-anchor="end">y (m)</text>"#, left - 6.0, top - 8.0);

    for path in paths {
        let pts: Vec<(f64, f64)> = path.points.iter().map(|&(x, y)| (px(x), py(y))).collect();
        let listed: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
        let color = escape(path.color);
        let _ = writeln!(
            svg,
            r#"<polyline fill="none" stroke="{color}" stroke-width="2" points="{}"/>"#,
            listed.join(" ")
        );
        for (x, y, heading) in arrows(&pts, 8) {
            let _ = writeln!(
                svg,
                r#"<polygon class="arrow" points="{}" fill="{color}"/>"#,
                arrowhead(x, y, heading)
            );
        }
        if let Some(&(x, y)) = pts.first() {
            let _ = writeln!(
                svg,
                r#"<circle class="start" cx="{x:.1}" cy="{y:.1}" r="5" fill="white" stroke="{color}" stroke-width="2"/>"#
            );
        }
    }
    for frame in frames {
        let (x, y) = (frame.pose.x(), frame.pose.y());
        let ex = frame.pose.transform_point(frametree::nalgebra::Point2::new(axis, 0.0));
        let ey = frame.pose.transform_point(frametree::nalgebra::Point2::new(0.0, axis));
        for (end, color) in [(ex, "#d22"), (ey, "#2a2")] {
            let _ = writeln!(
                svg,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{color}" stroke-width="2"/>"#,
                px(x),
                py(y),
                px(end.x),
                py(end.y)
            );
        }
        let _ = writeln!(
            svg,
            r#"<text x="{:.1}" y="{:.1}">{}</text>"#,
            px(x) + 4.0,
            py(y) + 14.0,
            escape(frame.name)
        );
    }

    // The legend: one row of paths, one of what the marks mean.
    let path_items: Vec<(Mark, &str)> =
        paths.iter().map(|p| (Mark::Line(escape(p.color)), p.label)).collect();
    legend_row(&mut svg, left, top + side + 60.0, &path_items);
    let marks = [
        (Mark::Start, "start"),
        (Mark::Arrow, "direction of travel"),
        (Mark::Line("#d22".to_owned()), "a frame's x axis"),
        (Mark::Line("#2a2".to_owned()), "its y axis"),
    ];
    legend_row(&mut svg, left, top + side + 82.0, &marks);
    svg.push_str("</svg>\n");
    svg
}

/// The points of an arrowhead at (`x`, `y`) heading `heading` (radians, drawing coordinates):
/// computed here rather than by an SVG `transform`, which some renderers (ImageMagick's) apply
/// wrongly or not at all.
fn arrowhead(x: f64, y: f64, heading: f64) -> String {
    let (sin, cos) = heading.sin_cos();
    [(7.0, 0.0), (-5.0, -5.0), (-5.0, 5.0)]
        .map(|(u, v)| format!("{:.1},{:.1}", x + u * cos - v * sin, y + u * sin + v * cos))
        .join(" ")
}

/// What a legend item shows.
enum Mark {
    /// A line of this colour.
    Line(String),
    /// The start marker.
    Start,
    /// An arrowhead.
    Arrow,
}

/// One row of a legend from `x`: each item's mark (in a 20 × 10 box, in absolute coordinates:
/// no `transform`, see [`arrowhead`]) and label.
fn legend_row(svg: &mut String, mut x: f64, y: f64, items: &[(Mark, &str)]) {
    for (mark, label) in items {
        let _ = match mark {
            Mark::Line(color) => writeln!(
                svg,
                r#"<line x1="{x}" y1="{y}" x2="{}" y2="{y}" stroke="{color}" stroke-width="2"/>"#,
                x + 20.0
            ),
            Mark::Start => writeln!(
                svg,
                r##"<circle cx="{}" cy="{y}" r="5" fill="white" stroke="#555" stroke-width="2"/>"##,
                x + 10.0
            ),
            Mark::Arrow => {
                writeln!(svg, r##"<polygon points="{}" fill="#555"/>"##, arrowhead(x + 10.0, y, 0.0))
            }
        };
        let _ = writeln!(svg, r#"<text x="{}" y="{}">{}</text>"#, x + 26.0, y + 4.0, escape(label));
        x += 40.0 + 6.5 * label.chars().count() as f64;
    }
}

/// A grid coordinate as printed: `decimals` places, and no `-0`.
fn tick_label(v: f64, decimals: usize) -> String {
    let v = if v.abs() < 1e-9 { 0.0 } else { v };
    format!("{v:.decimals$}")
}

/// `n - 1` arrowheads evenly spaced along a polyline (in drawing coordinates): where each
/// goes and which way the path heads there (radians, drawing coordinates).
fn arrows(pts: &[(f64, f64)], n: usize) -> Vec<(f64, f64, f64)> {
    let lengths: Vec<f64> = pts.windows(2).map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1)).collect();
    let total: f64 = lengths.iter().sum();
    if total <= 0.0 || n < 2 {
        return Vec::new();
    }
    let mut out = Vec::new();
    let (mut walked, mut next) = (0.0, total / n as f64);
    for (w, len) in pts.windows(2).zip(&lengths) {
        while *len > 0.0 && walked + len >= next && out.len() < n - 1 {
            let t = (next - walked) / len;
            let (x, y) = (w[0].0 + t * (w[1].0 - w[0].0), w[0].1 + t * (w[1].1 - w[0].1));
            out.push((x, y, (w[1].1 - w[0].1).atan2(w[1].0 - w[0].0)));
            next += total / n as f64;
        }
        walked += len;
    }
    out
}

/// A latency distribution to plot: (latency µs, quantile) points.
pub struct Series<'a> {
    /// Its legend.
    pub label: &'a str,
    /// The points, latency increasing.
    pub points: &'a [(f64, f64)],
}

/// Latency distributions, one line each: latency (µs, log scale) against the percentile, on
/// a "nines" axis (p90, p99, p99.9, ...) so that the tail is as visible as the median.
pub fn distributions(title: &str, series: &[Series<'_>]) -> String {
    const COLORS: [&str; 10] = [
        "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
        "#17becf",
    ];
    let (width, height, left, right, top, bottom) = (760.0, 480.0, 60.0, 250.0, 40.0, 50.0);
    let all = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let (lo, hi) = all.fold((f64::MAX, f64::MIN), |(lo, hi), x| (lo.min(x), hi.max(x)));
    let (lo, hi) = if lo > hi {
        (1.0, 10.0)
    } else {
        (10f64.powf(lo.max(0.01).log10().floor()), 10f64.powf(hi.log10().ceil()))
    };
    let (plot_w, plot_h) = (width - left - right, height - top - bottom);
    let px =
        |us: f64| left + (us.max(lo).log10() - lo.log10()) / (hi.log10() - lo.log10()).max(1e-9) * plot_w;
    // Percentiles on a "nines" axis, as HDR histograms plot them: p90 at 1, p99 at 2, ...
    let nines = |q: f64| (-(1.0f64 - q).max(1e-5).log10()).clamp(0.0, 5.0);
    let py = |q: f64| top + (1.0 - nines(q) / 5.0) * plot_h;
    let mut svg = document(width, height, 11, left + plot_w / 2.0, 22, 14, title);
    let mut decade = lo;
    while decade <= hi * 1.0001 {
        x_gridline(&mut svg, px(decade), top, top + plot_h, &format!("{decade} µs"));
        decade *= 10.0;
    }
    for (q, label) in [
        (0.0, "p0"),
        (0.5, "p50"),
        (0.9, "p90"),
        (0.99, "p99"),
        (0.999, "p99.9"),
        (0.9999, "p99.99"),
        (1.0, "max"),
    ] {
        let y = py(q);
        let _ = writeln!(
            svg,
            r##"<line x1="{left}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#eee"/>"##,
            left + plot_w
        );
        let _ =
            writeln!(svg, r#"<text x="{}" y="{:.1}" text-anchor="end">{label}</text>"#, left - 6.0, y + 4.0);
    }
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="middle">latency (log scale)</text>"#,
        left + plot_w / 2.0,
        height - 12.0
    );
    for (i, s) in series.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let pts: Vec<String> =
            s.points.iter().map(|&(us, q)| format!("{:.1},{:.1}", px(us), py(q))).collect();
        let _ = writeln!(
            svg,
            r#"<polyline fill="none" stroke="{color}" stroke-width="2" points="{}"/>"#,
            pts.join(" ")
        );
        legend_entry(&mut svg, left + plot_w + 12.0, top + 12.0 + 16.0 * i as f64, color, s.label);
    }
    svg.push_str("</svg>\n");
    svg
}

/// A frame of a tree picture.
pub struct Node<'a> {
    /// Its name.
    pub name: &'a str,
    /// Its parent's name (`None` for a root).
    pub parent: Option<&'a str>,
    /// A short note under the name (kind, rate).
    pub note: String,
}

/// A picture of a frame tree: roots on top, children below their parent, leaves side by side.
pub fn tree(title: &str, nodes: &[Node<'_>]) -> String {
    // Lay out depth first: a leaf takes the next column, a parent sits over its children.
    let mut pos = vec![(0.0f64, 0usize); nodes.len()];
    let mut next_leaf = 0.0;
    fn place(
        i: usize,
        depth: usize,
        nodes: &[Node<'_>],
        children: &dyn Fn(&str) -> Vec<usize>,
        pos: &mut [(f64, usize)],
        next_leaf: &mut f64,
    ) {
        let kids = children(nodes[i].name);
        if kids.is_empty() || depth > nodes.len() {
            pos[i] = (*next_leaf, depth);
            *next_leaf += 1.0;
            return;
        }
        for &k in &kids {
            place(k, depth + 1, nodes, children, pos, next_leaf);
        }
        let mean = kids.iter().map(|&k| pos[k].0).sum::<f64>() / kids.len() as f64;
        pos[i] = (mean, depth);
    }
    let list = |p: &str| {
        nodes.iter().enumerate().filter(|(_, n)| n.parent == Some(p)).map(|(i, _)| i).collect::<Vec<_>>()
    };
    for (i, _) in nodes.iter().enumerate().filter(|(_, n)| n.parent.is_none()) {
        place(i, 0, nodes, &list, &mut pos, &mut next_leaf);
    }
    let (col, row, margin) = (150.0, 90.0, 40.0);
    let depth = pos.iter().map(|p| p.1).max().unwrap_or(0) as f64;
    let (width, height) =
        ((next_leaf.max(1.0)) * col + 2.0 * margin, (depth + 1.0) * row + 2.0 * margin + 20.0);
    let at = |i: usize| (margin + col / 2.0 + pos[i].0 * col, margin + 40.0 + pos[i].1 as f64 * row);

    let mut svg = document(width, height, 13, width / 2.0, 24, 15, title);
    for (i, n) in nodes.iter().enumerate() {
        if let Some(p) = n.parent.and_then(|p| nodes.iter().position(|m| m.name == p)) {
            let ((x1, y1), (x2, y2)) = (at(p), at(i));
            let _ = writeln!(
                svg,
                r##"<line x1="{x1:.1}" y1="{:.1}" x2="{x2:.1}" y2="{:.1}" stroke="#888"/>"##,
                y1 + 18.0,
                y2 - 18.0
            );
        }
    }
    for (i, n) in nodes.iter().enumerate() {
        let (x, y) = at(i);
        let _ = writeln!(
            svg,
            r##"<rect x="{:.1}" y="{:.1}" width="{}" height="36" rx="6" fill="#eef4fb" stroke="#1f77b4"/>"##,
            x - col / 2.0 + 8.0,
            y - 18.0,
            col - 16.0
        );
        let _ = writeln!(
            svg,
            r#"<text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            y - 2.0,
            escape(n.name)
        );
        let _ = writeln!(
            svg,
            r##"<text x="{x:.1}" y="{:.1}" text-anchor="middle" font-size="10" fill="#555">{}</text>"##,
            y + 12.0,
            escape(&n.note)
        );
    }
    svg.push_str("</svg>\n");
    svg
}

/// A vertical grid line at `x` from `top` to `bottom`, labelled under the plot.
fn x_gridline(svg: &mut String, x: f64, top: f64, bottom: f64, label: &str) {
    let _ = writeln!(svg, r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{bottom}" stroke="#ddd"/>"##);
    let _ = writeln!(
        svg,
        r#"<text x="{x:.1}" y="{}" text-anchor="middle">{}</text>"#,
        bottom + 16.0,
        escape(label)
    );
}

/// One entry of a legend on the right of a plot: a short line in `color` at (`x`, `y` − 4)
/// and `label` after it.
fn legend_entry(svg: &mut String, x: f64, y: f64, color: &str, label: &str) {
    let _ = writeln!(
        svg,
        r#"<line x1="{x}" y1="{:.1}" x2="{}" y2="{:.1}" stroke="{color}" stroke-width="2"/>"#,
        y - 4.0,
        x + 18.0,
        y - 4.0
    );
    let _ = writeln!(svg, r#"<text x="{}" y="{y:.1}">{}</text>"#, x + 24.0, escape(label));
}

/// A line of [`lines`].
pub struct Line<'a> {
    /// Its legend.
    pub label: &'a str,
    /// The points (x, y), x increasing.
    pub points: &'a [(f64, f64)],
}

/// Axes of [`lines`]: labels, and whether each is on a log scale.
pub struct Axes<'a> {
    /// What x is, with its unit.
    pub x: &'a str,
    /// What y is, with its unit.
    pub y: &'a str,
    /// x on a log scale.
    pub log_x: bool,
    /// y on a log scale.
    pub log_y: bool,
}

/// Lines of y against x with a marker at each point (a cost against a load), titled, with a
/// note under the title (what the plot shows in one sentence: a break-even, a slope).
pub fn lines(title: &str, note: &str, axes: &Axes<'_>, lines: &[Line<'_>]) -> String {
    const COLORS: [&str; 6] = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"];
    let (width, height, left, right, top, bottom) = (860.0, 480.0, 70.0, 330.0, 56.0, 50.0);
    let (plot_w, plot_h) = (width - left - right, height - top - bottom);
    let pts = || lines.iter().flat_map(|l| l.points.iter().copied());
    let range = |vals: Vec<f64>, log: bool| {
        let (lo, hi) = vals.iter().fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        match (lo > hi, log) {
            (true, _) => (1.0, 10.0),
            (false, true) => (
                10f64.powf(lo.max(1e-9).log10().floor()),
                10f64.powf(hi.max(1e-9).log10().ceil().max(lo.max(1e-9).log10().floor() + 1.0)),
            ),
            (false, false) => (0.0, if hi > 0.0 { hi * 1.1 } else { 1.0 }),
        }
    };
    let (x_lo, x_hi) = range(pts().map(|p| p.0).collect(), axes.log_x);
    let (y_lo, y_hi) = range(pts().map(|p| p.1).collect(), axes.log_y);
    let scale = |v: f64, lo: f64, hi: f64, log: bool| match log {
        true => (v.max(lo).log10() - lo.log10()) / (hi.log10() - lo.log10()).max(1e-9),
        false => (v - lo) / (hi - lo).max(1e-9),
    };
    let px = |x: f64| left + scale(x, x_lo, x_hi, axes.log_x) * plot_w;
    let py = |y: f64| top + (1.0 - scale(y, y_lo, y_hi, axes.log_y)) * plot_h;
    let mut svg = document(width, height, 11, left + plot_w / 2.0, 22, 14, title);
    let _ = writeln!(
        svg,
        r#"<text x="{:.1}" y="40" text-anchor="middle">{}</text>"#,
        left + plot_w / 2.0,
        escape(note)
    );
    let ticks = |lo: f64, hi: f64, log: bool| -> Vec<f64> {
        match log {
            true => std::iter::successors(Some(lo), |v| Some(v * 10.0))
                .take_while(|v| *v <= hi * 1.0001)
                .collect(),
            false => (0..=5).map(|i| lo + (hi - lo) * i as f64 / 5.0).collect(),
        }
    };
    for x in ticks(x_lo, x_hi, axes.log_x) {
        x_gridline(&mut svg, px(x), top, top + plot_h, &tick_label(x, 0));
    }
    for y in ticks(y_lo, y_hi, axes.log_y) {
        let gy = py(y);
        let _ = writeln!(
            svg,
            r##"<line x1="{left}" y1="{gy:.1}" x2="{}" y2="{gy:.1}" stroke="#eee"/>"##,
            left + plot_w
        );
        let decimals = if axes.log_y || y_hi >= 10.0 { 0 } else { 1 };
        let _ = writeln!(
            svg,
            r#"<text x="{}" y="{:.1}" text-anchor="end">{}</text>"#,
            left - 6.0,
            gy + 4.0,
            tick_label(y, decimals)
        );
    }
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
        left + plot_w / 2.0,
        height - 12.0,
        escape(axes.x)
    );
    let _ = writeln!(
        svg,
        r#"<text x="16" y="{0:.1}" text-anchor="middle" transform="rotate(-90 16 {0:.1})">{1}</text>"#,
        top + plot_h / 2.0,
        escape(axes.y)
    );
    for (i, l) in lines.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let path: Vec<String> = l.points.iter().map(|&(x, y)| format!("{:.1},{:.1}", px(x), py(y))).collect();
        let _ = writeln!(
            svg,
            r#"<polyline fill="none" stroke="{color}" stroke-width="2" points="{}"/>"#,
            path.join(" ")
        );
        for &(x, y) in l.points {
            let _ = writeln!(svg, r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="{color}"/>"#, px(x), py(y));
        }
        legend_entry(&mut svg, left + plot_w + 12.0, top + 12.0 + 16.0 * i as f64, color, l.label);
    }
    svg.push_str("</svg>\n");
    svg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_every_frame_and_path_and_escapes_them() {
        let points = [(0.0, 0.0), (1.0, 1.0), (2.0, 0.0)];
        let svg = plot(
            "a <test>",
            &[Path { label: "laser & co", color: "blue", points: &points }],
            &[
                Frame { name: "map", pose: Se2::identity() },
                Frame { name: "odom", pose: Se2::new(1.0, 0.5, 0.3) },
            ],
        );
        assert!(svg.starts_with("<?xml") && svg.trim_end().ends_with("</svg>"));
        for text in ["a &lt;test&gt;", "laser &amp; co", ">map<", ">odom<", "<polyline"] {
            assert!(svg.contains(text), "{text}");
        }
    }

    #[test]
    fn a_plot_has_metre_ticks_axis_names_a_start_arrows_and_a_legend() {
        // A path from (0, 0) to (2, 0): ticks every 0.2 m or so, labelled in metres.
        let points: Vec<(f64, f64)> = (0..=20).map(|i| (i as f64 * 0.1, 0.0)).collect();
        let svg = plot("t", &[Path { label: "robot", color: "#123456", points: &points }], &[]);
        for text in [
            ">x (m)<",
            ">y (m)<",
            ">0.0<",
            ">1.0<",
            ">2.0<",
            ">start<",
            ">direction of travel<",
            ">a frame's x axis<",
            ">robot<",
        ] {
            assert!(svg.contains(text), "{text} in\n{svg}");
        }
        assert_eq!(svg.matches(r#"class="start""#).count(), 1);
        assert_eq!(svg.matches(r#"class="arrow""#).count(), 7);
        assert!(!svg.contains(">-0.0<"), "no negative zero tick");
        // Only what every common renderer draws: no transforms, no markers.
        assert!(!svg.contains("transform=") && !svg.contains("marker"), "{svg}");
    }

    #[test]
    fn an_arrowhead_sits_on_its_point_and_heads_its_way() {
        // The tip 7 px ahead of the point, the base 5 px behind, on either side.
        assert_eq!(arrowhead(100.0, 50.0, 0.0), "107.0,50.0 95.0,45.0 95.0,55.0");
        assert_eq!(arrowhead(100.0, 50.0, std::f64::consts::FRAC_PI_2), "100.0,57.0 105.0,45.0 95.0,45.0");
    }

    #[test]
    fn arrows_are_spread_along_the_path_and_head_its_way() {
        let a = arrows(&[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)], 4);
        assert_eq!(a.len(), 3);
        assert!((a[0].0 - 5.0).abs() < 1e-9 && a[0].2.abs() < 1e-9);
        assert!((a[2].1 - 5.0).abs() < 1e-9 && (a[2].2 - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!(arrows(&[(1.0, 1.0), (1.0, 1.0)], 8).is_empty(), "a standing robot has no direction");
    }

    #[test]
    fn a_tree_names_every_frame_and_draws_every_link() {
        let nodes = [
            Node { name: "map", parent: None, note: "root".into() },
            Node { name: "odom", parent: Some("map"), note: "static".into() },
            Node { name: "base", parent: Some("odom"), note: "50 Hz".into() },
            Node { name: "dock", parent: Some("map"), note: "static".into() },
        ];
        let svg = tree("t", &nodes);
        for name in [">map<", ">odom<", ">base<", ">dock<", ">50 Hz<"] {
            assert!(svg.contains(name), "{name}");
        }
        assert_eq!(svg.matches("<line").count(), 3);
    }
}
