//! Plots of trajectories and sweep tables: panels grouped by quantity, made
//! with plotters (SVG, or PNG with an embedded font).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

/// One curve of a panel.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// One panel: the curves of one quantity.
pub struct Panel {
    pub y_label: String,
    pub series: Vec<Series>,
}

/// A physical quantity as plotted: its label, display unit and the factor
/// from SI to the display unit.
#[derive(Clone, Debug, PartialEq)]
pub struct Quantity {
    pub label: String,
    pub unit: String,
    pub factor: f64,
}

impl Quantity {
    pub fn axis_label(&self) -> String {
        if self.unit.is_empty() {
            self.label.clone()
        } else {
            format!("{} [{}]", self.label, self.unit)
        }
    }
}

/// The quantity of a variable whose SI unit is `unit` (as declared in the
/// model); anything unknown is plotted as is.
pub fn quantity_of_unit(unit: Option<&str>) -> Quantity {
    let q = |label: &str, unit: &str, factor: f64| Quantity {
        label: label.to_string(),
        unit: unit.to_string(),
        factor,
    };
    match unit.unwrap_or("") {
        "Pa" => q("pressure", "MPa", 1e-6),
        "m" => q("displacement", "mm", 1e3),
        "m/s" => q("velocity", "m/s", 1.0),
        "m3/s" => q("flow", "l/min", 6e4),
        "N" => q("force", "kN", 1e-3),
        "" | "1" => q("value", "", 1.0),
        other => q("value", other, 1.0),
    }
}

/// The SI unit guessed from a variable's last name segment (for CSV files,
/// which carry no units): `p`, `ps*`, `p_*` pressure; `x`, `xs`, `s`
/// displacement; `v`, `vs` velocity; `q`, `Q*` flow; `F*`, `f` force. The
/// subscripts of an array element do not count (`pipe.p[3]` is a pressure).
pub fn unit_from_name(name: &str) -> Option<&'static str> {
    let name = match name.strip_suffix(']').and_then(|s| s.rfind('[')) {
        Some(open) => &name[..open],
        None => name,
    };
    let last = name.rsplit('.').next().unwrap_or(name);
    if last == "p" || last.starts_with("ps") || last.starts_with("p_") {
        Some("Pa")
    } else if matches!(last, "x" | "xs" | "s") {
        Some("m")
    } else if matches!(last, "v" | "vs") {
        Some("m/s")
    } else if last == "q" || last.starts_with('Q') {
        Some("m3/s")
    } else if last.starts_with('F') || last == "f" {
        Some("N")
    } else {
        None
    }
}

/// Group time series into panels by quantity, converted to display units.
/// `columns` are (name, SI unit, values over `t`).
pub fn panels_by_unit(t: &[f64], columns: &[(String, Option<String>, Vec<f64>)]) -> Vec<Panel> {
    let mut groups: Vec<(Quantity, Panel)> = Vec::new();
    for (name, unit, values) in columns {
        let q = quantity_of_unit(unit.as_deref());
        let points = t
            .iter()
            .zip(values)
            .map(|(&a, &b)| (a, b * q.factor))
            .collect();
        let s = Series {
            name: name.clone(),
            points,
        };
        match groups.iter_mut().find(|(g, _)| *g == q) {
            Some((_, p)) => p.series.push(s),
            None => {
                let y_label = q.axis_label();
                groups.push((
                    q,
                    Panel {
                        y_label,
                        series: vec![s],
                    },
                ))
            }
        }
    }
    groups.into_iter().map(|(_, p)| p).collect()
}

fn register_font() {
    use std::sync::Once;
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Draw `panels` one above the other into `path` (`.svg` or `.png`).
/// `lines`: join the points (trajectories) or mark them (sweep results).
pub fn draw(path: &Path, x_label: &str, panels: &[Panel], lines: bool) -> Result<(), String> {
    if panels.is_empty() {
        return Err("nothing to plot".into());
    }
    register_font();
    let height = (300 * panels.len() as u32).clamp(360, 2400);
    let size = (1000, height);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let fail = |e: String| format!("cannot draw {}: {e}", path.display());
    match ext.as_deref() {
        Some("svg") => {
            let root = SVGBackend::new(path, size).into_drawing_area();
            draw_on(root, x_label, panels, lines).map_err(fail)
        }
        Some("png") => {
            let root = BitMapBackend::new(path, size).into_drawing_area();
            draw_on(root, x_label, panels, lines).map_err(fail)
        }
        _ => Err(format!(
            "`{}`: the plot file must end in .svg or .png",
            path.display()
        )),
    }
}

/// Distinct, readable line colours.
const COLORS: [(u8, u8, u8); 8] = [
    (31, 119, 180),
    (214, 39, 40),
    (44, 160, 44),
    (255, 127, 14),
    (148, 103, 189),
    (140, 86, 75),
    (23, 190, 207),
    (127, 127, 127),
];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let pad = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
        (lo - pad, hi + pad)
    } else {
        (lo - 0.05 * span, hi + 0.05 * span)
    }
}

fn draw_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    x_label: &str,
    panels: &[Panel],
    lines: bool,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    let areas = root.split_evenly((panels.len(), 1));
    let xs = || {
        panels
            .iter()
            .flat_map(|p| p.series.iter())
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .filter(|v| v.is_finite())
    };
    let (a, b) = (
        xs().fold(f64::INFINITY, f64::min),
        xs().fold(f64::NEG_INFINITY, f64::max),
    );
    // time axes span the data exactly; sweep axes get a margin
    let (x0, x1) = if lines && a.is_finite() && b > a {
        (a, b)
    } else {
        range(xs())
    };
    for (area, panel) in areas.iter().zip(panels) {
        let (y0, y1) = range(
            panel
                .series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1)),
        );
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(e)?;
        for (k, s) in panel.series.iter().enumerate() {
            let (r, g, b) = COLORS[k % COLORS.len()];
            let color = RGBColor(r, g, b).to_rgba();
            let pts = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite());
            let anno = if lines {
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                    .map_err(e)?
            } else {
                chart
                    .draw_series(pts.map(|p| Circle::new(p, 4, color.filled())))
                    .map_err(e)?
            };
            anno.label(s.name.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// A CSV file of `hydro simulate`: the header and the columns.
pub struct Csv {
    pub names: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

/// Read a CSV of numbers with a header line.
pub fn read_csv(path: &Path) -> Result<Csv, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = lines
        .next()
        .ok_or_else(|| format!("{}: the file is empty", path.display()))?;
    let names: Vec<String> = crate::simulate::csv_fields(header)
        .into_iter()
        .map(|s| s.trim().to_string())
        .collect();
    let mut columns = vec![Vec::new(); names.len()];
    for (k, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != names.len() {
            return Err(format!(
                "{}:{}: {} fields, the header has {}",
                path.display(),
                k + 2,
                fields.len(),
                names.len()
            ));
        }
        for (c, f) in fields.iter().enumerate() {
            let v = f.trim().parse::<f64>().map_err(|_| {
                format!(
                    "{}:{}: `{}` is not a number",
                    path.display(),
                    k + 2,
                    f.trim()
                )
            })?;
            columns[c].push(v);
        }
    }
    Ok(Csv { names, columns })
}

/// Check that a plot file ends in .svg or .png.
pub fn check_path(p: &std::path::Path) -> Result<(), String> {
    match p
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("svg") | Some("png") => Ok(()),
        _ => Err(format!(
            "`{}`: the plot file must end in .svg or .png",
            p.display()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_from_names() {
        for (name, unit) in [
            ("cylA.p", Some("Pa")),
            ("divider.psA", Some("Pa")),
            ("relief.p_cr", Some("Pa")),
            ("cylA.x", Some("m")),
            ("divider.xs", Some("m")),
            ("cylA.flange.s", Some("m")),
            ("cylA.v", Some("m/s")),
            ("divider.vs", Some("m/s")),
            ("tank.port.q", Some("m3/s")),
            ("pump.Qp", Some("m3/s")),
            ("cylA.F_ext", Some("N")),
            ("cylA.flange.f", Some("N")),
            ("pump.eta_v", None),
            ("setting.y", None),
            ("pipe.p[3]", Some("Pa")),
            ("pipe.q[51]", Some("m3/s")),
            ("cyl[2].x", Some("m")),
            ("x[2]", Some("m")),
            ("A[1,2]", None),
        ] {
            assert_eq!(unit_from_name(name), unit, "{name}");
        }
    }

    #[test]
    fn panels_group_by_quantity_in_display_units() {
        let t = [0.0, 1.0];
        let cols = vec![
            ("a.p".to_string(), Some("Pa".to_string()), vec![1e6, 2e6]),
            ("a.x".to_string(), Some("m".to_string()), vec![0.001, 0.002]),
            ("b.p".to_string(), Some("Pa".to_string()), vec![3e6, 4e6]),
        ];
        let panels = panels_by_unit(&t, &cols);
        assert_eq!(panels.len(), 2);
        assert_eq!(panels[0].y_label, "pressure [MPa]");
        assert_eq!(panels[0].series.len(), 2);
        assert_eq!(panels[0].series[1].points[1], (1.0, 4.0));
        assert_eq!(panels[1].y_label, "displacement [mm]");
        assert_eq!(panels[1].series[0].points[0], (0.0, 1.0));
    }
}
