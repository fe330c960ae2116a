//! SVG figures with plotters. Each function takes plain data (tested on its own) and returns
//! the SVG text; nothing here knows about airframes.

use plotters::prelude::*;

/// One named line of a chart.
pub struct Series {
    /// Legend label.
    pub label: String,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
    /// Dashed (references, limits) rather than solid.
    pub dashed: bool,
}

/// A line chart.
pub struct LineChart {
    /// Title.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// X intervals to shade (saturation).
    pub shaded: Vec<(f64, f64)>,
    /// Logarithmic x axis.
    pub log_x: bool,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// A colour of the palette, cycling.
pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// `[lo, hi]` covering `values` with a 5 % margin (a unit range around a constant).
pub fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 * (1.0 + lo.abs()) {
        return (lo - 0.5, hi + 0.5);
    }
    let m = 0.05 * (hi - lo);
    (lo - m, hi + m)
}

type Result<T> = std::result::Result<T, String>;

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("plotting failed: {e:?}")
}

/// Renders a line chart.
pub fn line_chart(c: &LineChart, width: u32, height: u32) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (x0, x1) = range(c.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
        let (y0, y1) = range(c.series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(&c.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(64);
        if c.log_x {
            let (lx0, lx1) = (x0.max(1e-6), x1.max(x0.max(1e-6) * 10.0));
            let mut chart = builder
                .build_cartesian_2d((lx0..lx1).log_scale(), y0..y1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc(&c.x_label)
                .y_desc(&c.y_label)
                .draw()
                .map_err(err)?;
            for (i, s) in c.series.iter().enumerate() {
                let style = colour(i).stroke_width(2);
                chart
                    .draw_series(LineSeries::new(s.points.iter().copied(), style))
                    .map_err(err)?
                    .label(s.label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour(i)));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(err)?;
        } else {
            let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?;
            chart
                .configure_mesh()
                .x_desc(&c.x_label)
                .y_desc(&c.y_label)
                .draw()
                .map_err(err)?;
            for &(a, b) in &c.shaded {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a, y0), (b, y1)],
                        RGBColor(255, 200, 200).mix(0.5).filled(),
                    )))
                    .map_err(err)?;
            }
            for (i, s) in c.series.iter().enumerate() {
                let style = colour(i).stroke_width(if s.dashed { 1 } else { 2 });
                let drawn = if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(s.points.iter().copied(), 6, 4, style))
                        .map_err(err)?
                } else {
                    chart
                        .draw_series(LineSeries::new(s.points.iter().copied(), style))
                        .map_err(err)?
                };
                drawn
                    .label(s.label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour(i)));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// One closed outline of a plane chart.
pub struct Outline {
    /// Legend label.
    pub label: String,
    /// Vertices, in order.
    pub points: Vec<(f64, f64)>,
}

/// A point of a plane chart: a marker with a text label.
pub struct Marker {
    /// Where.
    pub at: (f64, f64),
    /// Radius, pixels.
    pub radius: i32,
    /// Label drawn beside it.
    pub label: String,
    /// Palette index.
    pub colour: usize,
    /// A short segment from `at` to here (thrust axis), if any.
    pub towards: Option<(f64, f64)>,
}

/// Closed outlines and markers on equal-scale axes.
pub struct PlaneChart {
    /// Title.
    pub title: String,
    /// Horizontal axis label.
    pub x_label: String,
    /// Vertical axis label.
    pub y_label: String,
    /// Outlines (closed polygons).
    pub outlines: Vec<Outline>,
    /// Markers.
    pub markers: Vec<Marker>,
}

/// Width of the legend panel beside a plane chart, px.
const LEGEND_PANEL: u32 = 190;

/// Renders a plane chart with the same scale on both axes. Its legend sits in a panel to the
/// right of the square plot: drawn inside, it covered the attainable sets it names.
pub fn plane_chart(c: &PlaneChart, size: u32) -> Result<String> {
    let mut svg = String::new();
    {
        let panel = if c.outlines.is_empty() {
            0
        } else {
            LEGEND_PANEL
        };
        let whole = SVGBackend::with_string(&mut svg, (size + panel, size)).into_drawing_area();
        whole.fill(&WHITE).map_err(err)?;
        let (root, legend) = whole.split_horizontally(size);
        let xs = c
            .outlines
            .iter()
            .flat_map(|o| o.points.iter().map(|p| p.0))
            .chain(c.markers.iter().map(|m| m.at.0));
        let ys = c
            .outlines
            .iter()
            .flat_map(|o| o.points.iter().map(|p| p.1))
            .chain(c.markers.iter().map(|m| m.at.1));
        let (x0, x1) = range(xs);
        let (y0, y1) = range(ys);
        let half = 0.5 * (x1 - x0).max(y1 - y0) * 1.1;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let mut chart = ChartBuilder::on(&root)
            .caption(&c.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(&c.x_label)
            .y_desc(&c.y_label)
            .draw()
            .map_err(err)?;
        for (i, o) in c.outlines.iter().enumerate() {
            let mut closed = o.points.clone();
            if let Some(first) = o.points.first() {
                closed.push(*first);
            }
            let style = colour(i).stroke_width(if i == 0 { 3 } else { 1 });
            chart
                .draw_series(LineSeries::new(closed, style))
                .map_err(err)?;
            let y = 40 + 20 * i as i32;
            legend
                .draw(&PathElement::new(vec![(8, y), (26, y)], style))
                .map_err(err)?;
            legend
                .draw(&Text::new(o.label.clone(), (32, y - 7), ("sans-serif", 13)))
                .map_err(err)?;
        }
        for m in &c.markers {
            if let Some(to) = m.towards {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![m.at, to],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(err)?;
            }
            let style = colour(m.colour).filled();
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(m.at)
                        + Circle::new((0, 0), m.radius, style)
                        + Text::new(
                            m.label.clone(),
                            (m.radius + 2, -m.radius),
                            ("sans-serif", 13),
                        ),
                ))
                .map_err(err)?;
        }
        whole.present().map_err(err)?;
    }
    Ok(svg)
}

/// Counts of `values` in `bins` equal bins over their range: `(bin start, bin end, count)`.
pub fn histogram(values: &[f64], bins: usize) -> Vec<(f64, f64, usize)> {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    if !lo.is_finite() || bins == 0 {
        return Vec::new();
    }
    let width = ((hi - lo) / bins as f64).max(1e-12);
    let mut counts = vec![0usize; bins];
    for v in values.iter().filter(|v| v.is_finite()) {
        let i = (((v - lo) / width) as usize).min(bins - 1);
        counts[i] += 1;
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(i, n)| (lo + i as f64 * width, lo + (i + 1) as f64 * width, n))
        .collect()
}

/// Renders a histogram.
pub fn histogram_chart(
    title: &str,
    x_label: &str,
    bins: &[(f64, f64, usize)],
    width: u32,
    height: u32,
) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (x0, x1) = range(bins.iter().flat_map(|b| [b.0, b.1]));
        let top = bins.iter().map(|b| b.2).max().unwrap_or(1).max(1) as f64 * 1.1;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(x0..x1, 0.0..top)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("runs")
            .draw()
            .map_err(err)?;
        chart
            .draw_series(bins.iter().map(|&(a, b, n)| {
                Rectangle::new([(a, 0.0), (b, n as f64)], colour(0).mix(0.7).filled())
            }))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_counts_every_finite_value_once_in_the_right_bin() {
        let v = [0.0, 0.1, 0.2, 0.9, 1.0, f64::NAN];
        let h = histogram(&v, 4);
        assert_eq!(h.len(), 4);
        assert_eq!(h.iter().map(|b| b.2).sum::<usize>(), 5);
        assert_eq!(h[0].2, 3);
        assert_eq!(h[3].2, 2);
        assert!((h[3].1 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ranges_have_margins_and_survive_constants_and_empties() {
        assert_eq!(range([1.0, 1.0].into_iter()), (0.5, 1.5));
        assert_eq!(range(std::iter::empty()), (0.0, 1.0));
        let (a, b) = range([0.0, 10.0, f64::NAN].into_iter());
        assert!((a + 0.5).abs() < 1e-12 && (b - 10.5).abs() < 1e-12);
    }

    #[test]
    fn a_plane_charts_legend_sits_beside_the_plot_not_on_it() {
        let square = |label: &str, r: f64| Outline {
            label: label.into(),
            points: vec![(-r, -r), (r, -r), (r, r), (-r, r)],
        };
        let c = PlaneChart {
            title: "roll/pitch".into(),
            x_label: "Mx".into(),
            y_label: "My".into(),
            outlines: vec![square("nominal", 1.0), square("rotor 1 stopped", 0.5)],
            markers: Vec::new(),
        };
        let svg = plane_chart(&c, 400).expect("svg");
        assert!(svg.contains("width=\"590\""), "{}", &svg[..100]);
        // Every legend label starts right of the 400 px square the data is drawn in.
        for label in ["nominal", "rotor 1 stopped"] {
            let at = svg.find(&format!(">\n{label}\n<")).expect("label");
            let tag = &svg[svg[..at].rfind("<text").expect("text tag")..at];
            let x: f64 = tag
                .split("x=\"")
                .nth(1)
                .and_then(|t| t.split('"').next())
                .and_then(|x| x.parse().ok())
                .expect("x");
            assert!(x > 400.0, "{label} at x = {x}");
        }
    }

    #[test]
    fn charts_render_every_series_as_svg() {
        let c = LineChart {
            title: "t <&>".into(),
            x_label: "t, s".into(),
            y_label: "m".into(),
            series: vec![
                Series {
                    label: "x".into(),
                    points: vec![(0.0, 0.0), (1.0, 1.0)],
                    dashed: false,
                },
                Series {
                    label: "ref".into(),
                    points: vec![(0.0, 0.0), (1.0, 0.5)],
                    dashed: true,
                },
            ],
            shaded: vec![(0.2, 0.4)],
            log_x: false,
        };
        let svg = line_chart(&c, 400, 300).expect("renders");
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"));
        assert!(svg.contains("t &lt;&amp;&gt;"), "title escaped");
        assert!(svg.matches("<polyline").count() >= 2);
    }
}
