//! A small SVG line/scatter plotter: axes, ticks, lines, points, dashed guides and a legend.
//! Output is a standalone `<svg>` element (no external assets), usable inline in HTML.

/// One data series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub line: bool,
    pub markers: bool,
    pub dashed: bool,
    /// Palette index; by default the series' position.
    pub color: Option<usize>,
}

impl Series {
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            name: name.into(),
            points,
            line: true,
            markers: false,
            dashed: false,
            color: None,
        }
    }

    pub fn points(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            markers: true,
            line: false,
            ..Series::line(name, points)
        }
    }

    pub fn with_markers(mut self) -> Self {
        self.markers = true;
        self
    }

    pub fn colored(mut self, palette_index: usize) -> Self {
        self.color = Some(palette_index);
        self
    }

    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// A dashed reference line at x = value (vertical) or y = value (horizontal).
#[derive(Debug, Clone, PartialEq)]
pub enum Guide {
    X(f64, String),
    Y(f64, String),
}

/// A plot.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_log: bool,
    pub series: Vec<Series>,
    pub guides: Vec<Guide>,
    /// Fixed y range; otherwise fitted to the data.
    pub y_range: Option<(f64, f64)>,
}

const W: f64 = 640.0;
const H: f64 = 400.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 20.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 55.0;
pub const PALETTE: [&str; 10] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];

/// Escapes text for XML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// "Nice" tick positions covering [lo, hi]: steps of 1, 2 or 5 × 10^k, about `n` of them.
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() as i64;
    let end = (hi / step).floor() as i64;
    (start..=end).map(|i| i as f64 * step).collect()
}

pub fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.0e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

impl Plot {
    fn finite_points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.series
            .iter()
            .flat_map(|s| s.points.iter().copied())
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!self.x_log || *x > 0.0))
    }

    /// Renders the plot as an `<svg>` element.
    pub fn render(&self) -> String {
        let pts: Vec<(f64, f64)> = self.finite_points().collect();
        let (mut x0, mut x1) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.0), b.max(p.0))
            });
        let (mut y0, mut y1) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.1), b.max(p.1))
            });
        for g in &self.guides {
            match g {
                Guide::X(v, _) if v.is_finite() && (!self.x_log || *v > 0.0) => {
                    x0 = x0.min(*v);
                    x1 = x1.max(*v);
                }
                Guide::Y(v, _) if v.is_finite() => {
                    y0 = y0.min(*v);
                    y1 = y1.max(*v);
                }
                _ => {}
            }
        }
        if !x0.is_finite() {
            (x0, x1) = (0.0, 1.0);
        }
        if !y0.is_finite() {
            (y0, y1) = (0.0, 1.0);
        }
        if let Some((a, b)) = self.y_range {
            (y0, y1) = (a, b);
        } else {
            let pad = if y1 > y0 { 0.06 * (y1 - y0) } else { 0.5 };
            y0 -= pad;
            y1 += pad;
        }
        let (tx0, tx1) = if self.x_log {
            (x0.log10(), x1.log10())
        } else {
            (x0, x1)
        };
        let (tx0, tx1) = if tx1 > tx0 {
            let pad = 0.03 * (tx1 - tx0);
            (tx0 - pad, tx1 + pad)
        } else {
            (tx0 - 0.5, tx1 + 0.5)
        };
        let named: Vec<(usize, &Series)> = self
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.name.is_empty())
            .collect();
        let legend_w = if named.is_empty() {
            0.0
        } else {
            40.0 + named
                .iter()
                .map(|(_, s)| s.name.chars().count())
                .max()
                .unwrap_or(0) as f64
                * 6.5
        };
        let width = W + legend_w;
        let pw = W - LEFT - RIGHT;
        let ph = H - TOP - BOTTOM;
        let sx = |x: f64| {
            let t = if self.x_log { x.log10() } else { x };
            LEFT + (t - tx0) / (tx1 - tx0) * pw
        };
        let sy = |y: f64| TOP + (1.0 - (y - y0) / (y1 - y0)) * ph;
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{H}\" viewBox=\"0 0 {width} {H}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"{width}\" height=\"{H}\" fill=\"white\"/>\n"
        );
        s.push_str(&format!(
            "<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\">{}</text>\n",
            W / 2.0,
            esc(&self.title)
        ));
        // Ticks and grid.
        let xt: Vec<f64> = if self.x_log {
            let lo = tx0.ceil() as i32;
            let hi = tx1.floor() as i32;
            let mut v: Vec<f64> = (lo..=hi).map(|e| 10f64.powi(e)).collect();
            if v.len() < 3 {
                v = (lo - 1..=hi)
                    .flat_map(|e| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(e)))
                    .filter(|x| x.log10() >= tx0 && x.log10() <= tx1)
                    .collect();
            }
            v
        } else {
            nice_ticks(tx0, tx1, 6)
        };
        for x in xt {
            let px = sx(x);
            s.push_str(&format!(
                "<line x1=\"{px:.1}\" y1=\"{TOP}\" x2=\"{px:.1}\" y2=\"{:.1}\" stroke=\"#e5e5e5\"/>\n<text x=\"{px:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n",
                TOP + ph,
                TOP + ph + 16.0,
                fmt_tick(x)
            ));
        }
        for y in nice_ticks(y0, y1, 6) {
            let py = sy(y);
            s.push_str(&format!(
                "<line x1=\"{LEFT}\" y1=\"{py:.1}\" x2=\"{:.1}\" y2=\"{py:.1}\" stroke=\"#e5e5e5\"/>\n<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>\n",
                LEFT + pw,
                LEFT - 6.0,
                py + 4.0,
                fmt_tick(y)
            ));
        }
        s.push_str(&format!(
            "<rect x=\"{LEFT}\" y=\"{TOP}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>\n"
        ));
        s.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n",
            LEFT + pw / 2.0,
            H - 12.0,
            esc(&self.x_label)
        ));
        s.push_str(&format!(
            "<text x=\"16\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {:.1})\">{}</text>\n",
            TOP + ph / 2.0,
            TOP + ph / 2.0,
            esc(&self.y_label)
        ));
        for g in &self.guides {
            match g {
                Guide::X(v, label) if v.is_finite() && (!self.x_log || *v > 0.0) => {
                    let px = sx(*v);
                    s.push_str(&format!(
                        "<line x1=\"{px:.1}\" y1=\"{TOP}\" x2=\"{px:.1}\" y2=\"{:.1}\" stroke=\"#555\" stroke-dasharray=\"5,4\"/>\n<text x=\"{:.1}\" y=\"{:.1}\" fill=\"#555\">{}</text>\n",
                        TOP + ph,
                        px + 4.0,
                        TOP + 14.0,
                        esc(label)
                    ));
                }
                Guide::Y(v, label) if v.is_finite() => {
                    let py = sy(*v);
                    s.push_str(&format!(
                        "<line x1=\"{LEFT}\" y1=\"{py:.1}\" x2=\"{:.1}\" y2=\"{py:.1}\" stroke=\"#555\" stroke-dasharray=\"5,4\"/>\n<text x=\"{:.1}\" y=\"{:.1}\" fill=\"#555\">{}</text>\n",
                        LEFT + pw,
                        LEFT + 6.0,
                        py - 4.0,
                        esc(label)
                    ));
                }
                _ => {}
            }
        }
        // Series, clipped to the plot area (the id is unique per title, for inlining many plots).
        let clip = format!(
            "clip-{:016x}",
            self.title
                .bytes()
                .fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64)
                    .wrapping_mul(0x100_0000_01b3))
        );
        s.push_str(&format!(
            "<clipPath id=\"{clip}\"><rect x=\"{LEFT}\" y=\"{TOP}\" width=\"{pw}\" height=\"{ph}\"/></clipPath>\n<g clip-path=\"url(#{clip})\">\n"
        ));
        for (i, se) in self.series.iter().enumerate() {
            let c = PALETTE[se.color.unwrap_or(i) % PALETTE.len()];
            let p: Vec<(f64, f64)> = se
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite() && (!self.x_log || *x > 0.0))
                .map(|(x, y)| (sx(x), sy(y)))
                .collect();
            if se.line && p.len() > 1 {
                let d: Vec<String> = p.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                let dash = if se.dashed {
                    " stroke-dasharray=\"6,4\""
                } else {
                    ""
                };
                s.push_str(&format!(
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"2\"{dash}/>\n",
                    d.join(" ")
                ));
            }
            if se.markers || (se.line && p.len() == 1) {
                for (x, y) in &p {
                    s.push_str(&format!(
                        "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"3.5\" fill=\"{c}\"/>\n"
                    ));
                }
            }
        }
        s.push_str("</g>\n");
        // Legend, right of the plot area.
        if !named.is_empty() {
            let lx = LEFT + pw + 12.0;
            let ly = TOP;
            let lh = 8.0 + 16.0 * named.len() as f64;
            s.push_str(&format!(
                "<rect x=\"{lx:.1}\" y=\"{ly:.1}\" width=\"{:.1}\" height=\"{lh:.1}\" fill=\"white\" stroke=\"#999\"/>\n",
                legend_w - 4.0
            ));
            for (row, (i, se)) in named.iter().enumerate() {
                let c = PALETTE[se.color.unwrap_or(*i) % PALETTE.len()];
                let y = ly + 14.0 + 16.0 * row as f64;
                if se.line {
                    let dash = if se.dashed {
                        " stroke-dasharray=\"6,4\""
                    } else {
                        ""
                    };
                    s.push_str(&format!(
                        "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{c}\" stroke-width=\"2\"{dash}/>\n",
                        lx + 6.0,
                        y - 4.0,
                        lx + 26.0,
                        y - 4.0
                    ));
                }
                if se.markers {
                    s.push_str(&format!(
                        "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{c}\"/>\n",
                        lx + 16.0,
                        y - 4.0
                    ));
                }
                s.push_str(&format!(
                    "<text x=\"{:.1}\" y=\"{:.1}\">{}</text>\n",
                    lx + 32.0,
                    y,
                    esc(&se.name)
                ));
            }
        }
        s.push_str("</svg>\n");
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice_and_cover_the_range() {
        let t = nice_ticks(0.0, 1.0, 5);
        let want = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0];
        assert_eq!(t.len(), want.len());
        assert!(
            t.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
            "{t:?}"
        );
        let t = nice_ticks(3.0, 97.0, 6);
        assert_eq!(t.first(), Some(&20.0));
        assert_eq!(t.last(), Some(&80.0));
    }

    #[test]
    fn renders_every_series_and_escapes_text() {
        let p = Plot {
            title: "a < b & c".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                Series::line("one", vec![(1.0, 1.0), (2.0, 4.0), (3.0, f64::NAN)]),
                Series::points("two", vec![(1.5, 2.0)]).dashed(),
            ],
            guides: vec![Guide::X(2.5, "x̂".into())],
            ..Plot::default()
        };
        let s = p.render();
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        assert!(s.contains("a &lt; b &amp; c"));
        assert_eq!(s.matches("<polyline").count(), 1);
        assert!(s.contains(">one</text>") && s.contains(">two</text>"));
        assert!(!s.contains("NaN"));
    }
}
