//! The plot of a recorded run: [`Sample`], the state at one moment, and [`plot_svg`], the run
//! as an SVG picture (`virtual_hull --plot`).

/// The state of the hull at one moment of a run, as `virtual_hull --plot` draws it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sample {
    /// Script time in ms since the start: the sum of the `run_ms` so far (a `set clock_ms`
    /// does not move it).
    pub t: u64,
    /// Signed duty by motor: left, right, rotate, elevate (−255…255).
    pub duty: [i16; 4],
    /// Output levels: laser, IR, cannon, front, rear, relay.
    pub levels: [bool; 6],
    /// The controller's battery reading in 0.01 V.
    pub battery_cv: u16,
    /// E-stop latched.
    pub estop: bool,
    /// The status byte's ERROR bit.
    pub error: bool,
}

/// The plot's rows: a name, and how to read it from a sample.
enum Row {
    /// A signed motor duty, −255…255, drawn as a step line around a zero line.
    Duty(&'static str, usize),
    /// The battery reading, drawn as a step line between the run's lowest and highest.
    Battery,
    /// An on/off signal, drawn as a bar where it is on.
    Level(&'static str, fn(&Sample) -> bool),
}

const PLOT_ROWS: [Row; 13] = [
    Row::Duty("left track", 0),
    Row::Duty("right track", 1),
    Row::Duty("turret rotate", 2),
    Row::Duty("turret elevate", 3),
    Row::Level("laser", |s| s.levels[0]),
    Row::Level("IR", |s| s.levels[1]),
    Row::Level("cannon", |s| s.levels[2]),
    Row::Level("front lights", |s| s.levels[3]),
    Row::Level("rear lights", |s| s.levels[4]),
    Row::Level("relay", |s| s.levels[5]),
    Row::Battery,
    Row::Level("E-stop", |s| s.estop),
    Row::Level("ERROR bit", |s| s.error),
];

/// A tick step for an axis of `span`: 1, 2 or 5 times a power of ten, at most ten ticks.
fn tick_step(span: u64) -> u64 {
    let mut step = 1u64;
    loop {
        for m in [1, 2, 5] {
            if span / (step * m) <= 10 {
                return step * m;
            }
        }
        step *= 10;
    }
}

/// The run `samples` recorded (`Sim::record`, with `ext`) as an SVG picture: one row per
/// motor (signed duty), per switched output, the battery, E-stop and the ERROR bit, over
/// script time. `end_ms` is the run's length (`Sim::elapsed_ms`). Hand-written SVG 1.1, no
/// scripts, no external resources.
pub fn plot_svg(title: &str, samples: &[Sample], end_ms: u64) -> String {
    use std::fmt::Write as _;
    const LEFT: f64 = 150.0;
    const WIDTH: f64 = 960.0;
    const RIGHT: f64 = 24.0;
    const TOP: f64 = 40.0;
    const ANALOG_H: f64 = 48.0;
    const LEVEL_H: f64 = 14.0;
    const GAP: f64 = 10.0;
    let end = samples.last().map_or(0, |s| s.t).max(end_ms).max(1);
    let pw = WIDTH - LEFT - RIGHT;
    let x = |t: u64| LEFT + t as f64 / end as f64 * pw;
    let (bmin, bmax) = samples.iter().fold((u16::MAX, 0u16), |(lo, hi), s| {
        (lo.min(s.battery_cv), hi.max(s.battery_cv))
    });
    let (bmin, bmax) = if bmin > bmax {
        (0, 1)
    } else {
        (bmin, bmax.max(bmin + 1))
    };
    let height: f64 = PLOT_ROWS
        .iter()
        .map(|r| match r {
            Row::Level(..) => LEVEL_H + GAP,
            _ => ANALOG_H + GAP,
        })
        .sum::<f64>()
        + TOP
        + 40.0;
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" viewBox="0 0 {WIDTH} {height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        svg,
        r#"<text x="{LEFT}" y="22" font-size="14" font-weight="bold">{} ({end} ms)</text>"#,
        esc(title)
    );
    let mut y = TOP;
    for row in &PLOT_ROWS {
        let h = match row {
            Row::Level(..) => LEVEL_H,
            _ => ANALOG_H,
        };
        let label = match row {
            Row::Duty(name, _) | Row::Level(name, _) => (*name).to_string(),
            Row::Battery if bmax == bmin + 1 && !samples.iter().any(|s| s.battery_cv == bmax) => {
                format!("battery {}.{:02} V", bmin / 100, bmin % 100)
            }
            Row::Battery => format!(
                "battery {}.{:02}–{}.{:02} V",
                bmin / 100,
                bmin % 100,
                bmax / 100,
                bmax % 100
            ),
        };
        let _ = writeln!(
            svg,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
            LEFT - 8.0,
            y + h / 2.0 + 4.0,
            esc(&label)
        );
        let _ = writeln!(
            svg,
            r##"<rect x="{LEFT}" y="{y:.1}" width="{pw:.1}" height="{h:.1}" fill="#f4f4f4"/>"##
        );
        match row {
            Row::Level(_, on) => {
                // A bar for each stretch the signal is on.
                let mut start = None;
                for (i, s) in samples.iter().enumerate() {
                    let next_t = samples.get(i + 1).map_or(end, |n| n.t);
                    match (on(s), start) {
                        (true, None) => start = Some(s.t),
                        (false, Some(t0)) => {
                            let _ = writeln!(
                                svg,
                                r##"<rect x="{:.2}" y="{y:.1}" width="{:.2}" height="{h:.1}" fill="#d9480f"/>"##,
                                x(t0),
                                (x(s.t) - x(t0)).max(0.8)
                            );
                            start = None;
                        }
                        _ => {}
                    }
                    if i + 1 == samples.len() {
                        if let Some(t0) = start {
                            let _ = writeln!(
                                svg,
                                r##"<rect x="{:.2}" y="{y:.1}" width="{:.2}" height="{h:.1}" fill="#d9480f"/>"##,
                                x(t0),
                                (x(next_t) - x(t0)).max(0.8)
                            );
                        }
                    }
                }
            }
            _ => {
                let value = |s: &Sample| -> f64 {
                    match row {
                        Row::Duty(_, m) => f64::from(s.duty[*m]) / 255.0, // −1…1
                        _ => {
                            (f64::from(s.battery_cv) - f64::from(bmin)) / f64::from(bmax - bmin)
                                * 2.0
                                - 1.0
                        }
                    }
                };
                let vy = |v: f64| y + h / 2.0 - v * (h / 2.0 - 2.0);
                if let Row::Duty(..) = row {
                    let _ = writeln!(
                        svg,
                        r##"<line x1="{LEFT}" y1="{0:.1}" x2="{1:.1}" y2="{0:.1}" stroke="#bbb"/>"##,
                        y + h / 2.0,
                        LEFT + pw
                    );
                }
                if let Some(first) = samples.first() {
                    let mut d = format!("M{:.2} {:.2}", x(first.t), vy(value(first)));
                    for s in &samples[1..] {
                        let _ = write!(d, " H{:.2} V{:.2}", x(s.t), vy(value(s)));
                    }
                    let _ = write!(d, " H{:.2}", x(end));
                    let _ = writeln!(
                        svg,
                        r##"<path d="{d}" fill="none" stroke="#1864ab" stroke-width="1.5"/>"##
                    );
                }
            }
        }
        y += h + GAP;
    }
    // The time axis.
    let step = tick_step(end);
    let mut t = 0;
    while t <= end {
        let _ = writeln!(
            svg,
            r##"<line x1="{0:.2}" y1="{TOP}" x2="{0:.2}" y2="{1:.1}" stroke="#ccc" stroke-dasharray="2,3"/><text x="{0:.2}" y="{2:.1}" text-anchor="middle">{t}</text>"##,
            x(t),
            y - GAP + 4.0,
            y + 12.0
        );
        t += step;
    }
    let _ = writeln!(
        svg,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="end">ms</text>"#,
        WIDTH - RIGHT,
        y + 28.0
    );
    svg.push_str("</svg>\n");
    svg
}
