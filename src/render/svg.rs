//! Line plots as plain SVG text (spec: `formats/plots.md`).
//!
//! Written directly (no plotting crate, no font files): a 640x400 canvas, a framed plot
//! area, 5 to 6 ticks per axis at "nice" values, a linear or log10 x axis, one
//! `<polyline>` per series (solid or dashed) and a legend box. Labels are `<text>`
//! elements in the generic `sans-serif` family, rendered by whatever views the file.
//! Numbers are printed with fixed precision, so the same data give the same bytes.

use std::fmt::Write as _;

/// One line of a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// `(x, y)` points, drawn in order.
    pub points: Vec<(f64, f64)>,
    /// Stroke colour, `#rrggbb`.
    pub colour: String,
    /// Dashed instead of solid.
    pub dashed: bool,
}

/// A line plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    /// Title above the plot area.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Log10 x axis (points with x <= 0 are dropped).
    pub log_x: bool,
    /// Fixed y range, or `None` to fit the data.
    pub y_range: Option<(f64, f64)>,
    /// The lines.
    pub series: Vec<Series>,
}

const W: f64 = 640.0;
const H: f64 = 400.0;
const L: f64 = 70.0;
const R: f64 = 20.0;
const T: f64 = 40.0;
const B: f64 = 55.0;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn nice_step(span: f64) -> f64 {
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let n = if f < 1.5 {
        1.0
    } else if f < 3.0 {
        2.0
    } else if f < 7.0 {
        5.0
    } else {
        10.0
    };
    n * mag
}

fn fmt_tick(v: f64, step: f64) -> String {
    let dec = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let v = if v.abs() < step * 1e-6 { 0.0 } else { v };
    format!("{v:.dec$}")
}

impl Plot {
    /// The SVG document.
    ///
    /// ```
    /// use cempack::render::svg::{Plot, Series};
    /// let p = Plot { title: "t".into(), x_label: "x".into(), y_label: "y".into(), log_x: false,
    ///     y_range: None, series: vec![Series { label: "a".into(), points: vec![(0.0, 0.0), (1.0, 1.0)],
    ///     colour: "#000000".into(), dashed: false }] };
    /// let s = p.to_svg();
    /// assert!(s.starts_with("<svg") && s.contains("<polyline"));
    /// ```
    pub fn to_svg(&self) -> String {
        let tx = |x: f64| if self.log_x { x.log10() } else { x };
        let pts: Vec<(f64, f64)> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(|p| p.0.is_finite() && p.1.is_finite() && (!self.log_x || p.0 > 0.0))
            .collect();
        let (mut x0, mut x1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
            (a.0.min(tx(p.0)), a.1.max(tx(p.0)))
        });
        let (mut y0, mut y1) = self.y_range.unwrap_or_else(|| {
            pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                (a.0.min(p.1), a.1.max(p.1))
            })
        });
        if !x0.is_finite() {
            (x0, x1) = (0.0, 1.0);
        }
        if !y0.is_finite() {
            (y0, y1) = (0.0, 1.0);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        if y1 <= y0 {
            y1 = y0 + 1.0;
        }
        if self.log_x {
            x0 = x0.floor();
            x1 = x1.ceil();
        }
        let (pw, ph) = (W - L - R, H - T - B);
        let sx = |x: f64| L + (tx(x) - x0) / (x1 - x0) * pw;
        let sxt = |t: f64| L + (t - x0) / (x1 - x0) * pw;
        let sy = |y: f64| T + ph - (y - y0) / (y1 - y0) * ph;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" font-family=\"sans-serif\" font-size=\"12\">"
        );
        let _ = writeln!(s, "<rect width=\"{W}\" height=\"{H}\" fill=\"#ffffff\"/>");
        let _ = writeln!(
            s,
            "<text x=\"{:.1}\" y=\"24\" text-anchor=\"middle\" font-size=\"15\">{}</text>",
            W / 2.0,
            esc(&self.title)
        );
        // Ticks and grid.
        let _ = writeln!(s, "<g stroke=\"#dddddd\" stroke-width=\"1\">");
        let mut xt: Vec<(f64, String)> = Vec::new();
        if self.log_x {
            let mut e = x0;
            while e <= x1 + 1e-9 {
                xt.push((e, fmt_tick(10f64.powf(e), 10f64.powf(e).min(1.0))));
                e += 1.0;
            }
        } else {
            let st = nice_step(x1 - x0);
            let mut v = (x0 / st).ceil() * st;
            while v <= x1 + 1e-9 * st {
                xt.push((v, fmt_tick(v, st)));
                v += st;
            }
        }
        let yst = nice_step(y1 - y0);
        let mut yt: Vec<(f64, String)> = Vec::new();
        let mut v = (y0 / yst).ceil() * yst;
        while v <= y1 + 1e-9 * yst {
            yt.push((v, fmt_tick(v, yst)));
            v += yst;
        }
        for (t, _) in &xt {
            let x = sxt(*t);
            let _ = writeln!(
                s,
                "<line x1=\"{x:.1}\" y1=\"{T:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\"/>",
                T + ph
            );
        }
        for (t, _) in &yt {
            let y = sy(*t);
            let _ = writeln!(
                s,
                "<line x1=\"{L:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\"/>",
                L + pw
            );
        }
        let _ = writeln!(s, "</g>");
        let _ = writeln!(
            s,
            "<rect x=\"{L}\" y=\"{T}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"#000000\"/>"
        );
        for (t, l) in &xt {
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{l}</text>",
                sxt(*t),
                T + ph + 16.0
            );
        }
        for (t, l) in &yt {
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{l}</text>",
                L - 6.0,
                sy(*t) + 4.0
            );
        }
        let _ = writeln!(
            s,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            L + pw / 2.0,
            H - 14.0,
            esc(&self.x_label)
        );
        let _ = writeln!(
            s,
            "<text x=\"16\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {:.1})\">{}</text>",
            T + ph / 2.0,
            T + ph / 2.0,
            esc(&self.y_label)
        );
        // Lines, clipped to the plot area.
        let _ = writeln!(
            s,
            "<clipPath id=\"area\"><rect x=\"{L}\" y=\"{T}\" width=\"{pw}\" height=\"{ph}\"/></clipPath>"
        );
        for se in &self.series {
            let mut p = String::new();
            for &(x, y) in &se.points {
                if !(x.is_finite() && y.is_finite()) || (self.log_x && x <= 0.0) {
                    continue;
                }
                let _ = write!(p, "{:.2},{:.2} ", sx(x), sy(y));
            }
            let dash = if se.dashed {
                " stroke-dasharray=\"6 4\""
            } else {
                ""
            };
            let _ = writeln!(
                s,
                "<polyline clip-path=\"url(#area)\" fill=\"none\" stroke=\"{}\" stroke-width=\"2\"{dash} points=\"{}\"/>",
                se.colour,
                p.trim_end()
            );
        }
        // Legend.
        let lx = L + pw - 190.0;
        let mut ly = T + 12.0;
        let _ = writeln!(
            s,
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"182\" height=\"{:.1}\" fill=\"#ffffff\" fill-opacity=\"0.85\" stroke=\"#999999\"/>",
            lx - 6.0,
            T + 4.0,
            self.series.len() as f64 * 18.0 + 8.0
        );
        for se in &self.series {
            let dash = if se.dashed {
                " stroke-dasharray=\"6 4\""
            } else {
                ""
            };
            let _ = writeln!(
                s,
                "<line x1=\"{lx:.1}\" y1=\"{ly:.1}\" x2=\"{:.1}\" y2=\"{ly:.1}\" stroke=\"{}\" stroke-width=\"2\"{dash}/>",
                lx + 24.0,
                se.colour
            );
            let _ = writeln!(
                s,
                "<text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
                lx + 30.0,
                ly + 4.0,
                esc(&se.label)
            );
            ly += 18.0;
        }
        s.push_str("</svg>\n");
        s
    }
}

fn cumulative(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = points.to_vec();
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = p.iter().map(|q| q.1).sum();
    let mut acc = 0.0;
    p.iter()
        .map(|&(d, f)| {
            acc += f;
            (d, if total > 0.0 { acc / total } else { 0.0 })
        })
        .collect()
}

/// Requested vs achieved PSD: cumulative volume fraction passing against diameter (um,
/// log axis). Both inputs are differential `(diameter_um, volume fraction)` lists (any
/// order, any total: each is normalised to 1).
///
/// ```
/// let s = cempack::render::svg::psd_plot(&[(1.0, 0.5), (10.0, 0.5)], &[(1.0, 0.4), (10.0, 0.6)]);
/// assert!(s.contains("requested") && s.contains("achieved"));
/// ```
pub fn psd_plot(requested: &[(f64, f64)], achieved: &[(f64, f64)]) -> String {
    Plot {
        title: "Particle size distribution".into(),
        x_label: "diameter (um)".into(),
        y_label: "cumulative volume fraction".into(),
        log_x: true,
        y_range: Some((0.0, 1.0)),
        series: vec![
            Series {
                label: "requested".into(),
                points: cumulative(requested),
                colour: "#1f5fbf".into(),
                dashed: true,
            },
            Series {
                label: "achieved".into(),
                points: cumulative(achieved),
                colour: "#c0392b".into(),
                dashed: false,
            },
        ],
    }
    .to_svg()
}

/// Solid fraction along an axis: `profile[k]` is the fraction of plane `k`, drawn at
/// `k * resolution_um`.
///
/// ```
/// let s = cempack::render::svg::profile_plot(&[0.4, 0.5, 0.45], 1.0, "z");
/// assert!(s.contains("solid fraction"));
/// ```
pub fn profile_plot(profile: &[f64], resolution_um: f64, axis: &str) -> String {
    let mean = profile.iter().sum::<f64>() / profile.len().max(1) as f64;
    let last = (profile.len().max(1) - 1) as f64 * resolution_um;
    Plot {
        title: format!("Solid fraction along {axis}"),
        x_label: format!("{axis} (um)"),
        y_label: "solid fraction".into(),
        log_x: false,
        y_range: Some((0.0, 1.0)),
        series: vec![
            Series {
                label: "per plane".into(),
                points: profile
                    .iter()
                    .enumerate()
                    .map(|(k, &v)| (k as f64 * resolution_um, v))
                    .collect(),
                colour: "#2c3e50".into(),
                dashed: false,
            },
            Series {
                label: format!("mean {mean:.4}"),
                points: vec![(0.0, mean), (last, mean)],
                colour: "#c0392b".into(),
                dashed: true,
            },
        ],
    }
    .to_svg()
}

/// Target vs measured normalised two-point correlation of one split.
///
/// ```
/// let s = cempack::render::svg::correlation_plot("silicates", &[0.0, 1.0], &[1.0, 0.7], &[1.0, 0.6]);
/// assert!(s.contains("silicates"));
/// ```
pub fn correlation_plot(name: &str, r_um: &[f64], target: &[f64], measured: &[f64]) -> String {
    let lo = target
        .iter()
        .chain(measured)
        .copied()
        .fold(0.0f64, f64::min)
        .min(0.0);
    Plot {
        title: format!("Two-point correlation, {name} split"),
        x_label: "r (um)".into(),
        y_label: "normalised S(r)".into(),
        log_x: false,
        y_range: Some((lo, 1.0)),
        series: vec![
            Series {
                label: "target (measured on SEM)".into(),
                points: r_um.iter().copied().zip(target.iter().copied()).collect(),
                colour: "#1f5fbf".into(),
                dashed: true,
            },
            Series {
                label: "this image".into(),
                points: r_um.iter().copied().zip(measured.iter().copied()).collect(),
                colour: "#c0392b".into(),
                dashed: false,
            },
        ],
    }
    .to_svg()
}
