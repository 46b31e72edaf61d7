//! The run report: `report.md` with the staged-fit tables and the paper's structure comparisons,
//! plus PNG figures (`convergence.png`, one `fit_<label>.png` per staged step).
//!
//! Text is drawn with the DejaVu Sans bytes embedded in the binary (plotters' `ab_glyph`
//! backend), so figures render the same on hosts without any system fonts. (Should anything in
//! the build enable plotters' `ttf` feature, plotters would prefer system fonts again.)

use anyhow::{anyhow, ensure, Context, Result};
use biomim_protocol::ga::{JointFit, LegLinks, RunSummary, Stats, StepId, StepSummary, Structure};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;
use std::collections::HashSet;
use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Everything the report shows, borrowed from the finished run.
pub struct ReportInput<'a> {
    /// e.g. `biomim run 20261213T010203Z-paper`.
    pub title: &'a str,
    pub run_id: &'a str,
    /// The command line that made the run.
    pub command: &'a str,
    /// The experiment config the run used, shown in a collapsed block.
    pub config_toml: &'a str,
    pub steps: &'a [StepSummary],
    pub summary: &'a RunSummary,
    /// Worker instances that took part.
    pub workers: &'a [String],
}

/// Pixel size of `convergence.png`.
pub const CONVERGENCE_SIZE: (u32, u32) = (1000, 600);

/// One joint's panel in a `fit_<label>.png`.
const PANEL_SIZE: (u32, u32) = (400, 280);
const FIT_COLUMNS: usize = 3;
/// The band above the panels holding the figure title and the colour key.
const FIT_HEADER_H: u32 = 60;

/// Pixel size of a `fit_<label>.png` with `joints` panels.
pub fn fit_figure_size(joints: usize) -> (u32, u32) {
    let cols = joints.clamp(1, FIT_COLUMNS) as u32;
    let rows = joints.div_ceil(FIT_COLUMNS).max(1) as u32;
    (cols * PANEL_SIZE.0, FIT_HEADER_H + rows * PANEL_SIZE.1)
}

/// The GA's score for a failed or diverging network; means above it say nothing on a log axis.
const WORST_ERROR: f64 = 1000.0;
/// Floor for the log axis, so a perfect (zero) error still has a place on it.
const MIN_ERROR: f64 = 1e-3;

/// plotters' own defaults (tick labels, legends) ask for this family, so the embedded font must
/// be registered under it.
const FONT: &str = "sans-serif";

// Same colours as the Rerun bridge, so the live view and the report read alike.
const TARGET_COLOUR: RGBColor = RGBColor(0x3a, 0x7b, 0xd5);
const BAND_COLOUR: RGBColor = RGBColor(0x9b, 0xbb, 0xe8);
const OUTPUT_COLOUR: RGBColor = RGBColor(0xe4, 0x57, 0x2e);

/// Tableau 10: distinguishable and colour-blind tolerable; cycled if there are more steps.
pub(crate) const STEP_COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Writes the figures and `report.md` into `dir` (which must exist); returns the files written.
///
/// Figures without data (no logbook in any step, a step without `best_fit`) are left out and the
/// report says so, rather than failing the whole report.
pub fn write_report(dir: &Path, input: &ReportInput<'_>) -> Result<Vec<PathBuf>> {
    register_embedded_font()?;
    let mut written = Vec::new();

    let convergence = dir.join("convergence.png");
    let has_convergence = input.steps.iter().any(|s| !s.logbook.is_empty());
    if has_convergence {
        draw_convergence(&convergence, input.steps).with_context(|| format!("drawing {}", convergence.display()))?;
        written.push(convergence);
    }

    let fit_names = fit_file_names(input.steps);
    for (step, name) in input.steps.iter().zip(&fit_names) {
        if let Some(name) = name {
            let path = dir.join(name);
            draw_fit(&path, step).with_context(|| format!("drawing {}", path.display()))?;
            written.push(path);
        }
    }

    let md = render_markdown(input, has_convergence, &fit_names).map_err(|_| anyhow!("formatting report.md"))?;
    let md_path = dir.join("report.md");
    std::fs::write(&md_path, md).with_context(|| format!("writing {}", md_path.display()))?;
    written.push(md_path);
    Ok(written)
}

/// Registers the embedded font for every figure writer of this crate.
pub fn ensure_font() -> Result<()> {
    register_embedded_font()
}

fn register_embedded_font() -> Result<()> {
    // plotters keeps one process-wide font table; parsing the font again on every report would
    // only repeat the same work.
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok =
        *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok() && register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok());
    ensure!(ok, "the embedded DejaVu Sans font could not be parsed");
    Ok(())
}

/// `fit_<label>.png` for each step with a fit. Labels become file names, so anything outside
/// `[A-Za-z0-9._-]` is replaced and a repeated label gets the step index appended, so one step's
/// figure never overwrites another's.
fn fit_file_names(steps: &[StepSummary]) -> Vec<Option<String>> {
    let mut used = HashSet::new();
    steps
        .iter()
        .map(|s| {
            if s.best_fit.is_empty() {
                return None;
            }
            let safe: String = s.label.chars().map(|c| if c.is_ascii_alphanumeric() || "._-".contains(c) { c } else { '_' }).collect();
            let mut name = format!("fit_{safe}.png");
            if !used.insert(name.clone()) {
                name = format!("fit_{safe}_{}.png", s.step_index);
                used.insert(name.clone());
            }
            Some(name)
        })
        .collect()
}

/// One step's curves in `convergence.png`: (generation, error) points.
struct Convergence<'a> {
    label: &'a str,
    best: Vec<(u32, f64)>,
    mean: Vec<(u32, f64)>,
}

fn draw_convergence(path: &Path, steps: &[StepSummary]) -> Result<()> {
    let curves: Vec<Convergence<'_>> = steps
        .iter()
        .filter(|s| !s.logbook.is_empty())
        .map(|s| {
            let points = |f: fn(&Stats) -> f64| -> Vec<(u32, f64)> {
                s.logbook.iter().enumerate().filter(|(_, st)| f(st).is_finite()).map(|(g, st)| (g as u32, f(st).clamp(MIN_ERROR, WORST_ERROR))).collect()
            };
            Convergence { label: &s.label, best: points(|st| st.min), mean: points(|st| st.mean) }
        })
        .collect();

    let all_points = || curves.iter().flat_map(|c| c.best.iter().chain(&c.mean));
    let last_gen = all_points().map(|p| p.0).max().unwrap_or(0).max(1);
    let (lo, hi) = all_points().map(|p| p.1).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| (lo.min(y), hi.max(y)));
    // Whole decades keep the log axis' ticks on round numbers.
    let (y_lo, y_hi) = if lo.is_finite() && hi.is_finite() {
        let y_lo = 10f64.powf(lo.log10().floor());
        (y_lo, 10f64.powf(hi.log10().ceil()).max(y_lo * 10.0))
    } else {
        (0.1, WORST_ERROR)
    };

    let root = BitMapBackend::new(path, CONVERGENCE_SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Convergence of the staged fit", (FONT, 24).into_font().style(FontStyle::Bold))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(0..last_gen, (y_lo..y_hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("generation")
        .y_desc("error E = √(mean over joints of (RMS/SD)²)")
        .axis_desc_style((FONT, 16))
        .label_style((FONT, 13))
        .y_label_formatter(&|v| short_number(*v))
        .draw()?;

    for (curve, colour) in curves.iter().zip(STEP_COLOURS.iter().cycle()) {
        let colour = *colour;
        chart
            .draw_series(LineSeries::new(curve.best.iter().copied(), colour.stroke_width(2)))?
            .label(curve.label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], colour.stroke_width(3)));
        chart.draw_series(DashedLineSeries::new(curve.mean.iter().copied(), 6, 4, colour.stroke_width(1)))?;
    }
    // Key entries for the two line styles, which the per-step colours alone don't explain.
    chart.draw_series(std::iter::empty::<PathElement<(u32, f64)>>())?.label("solid: best (min)").legend(|(x, y)| PathElement::new([(x, y), (x + 24, y)], BLACK.stroke_width(2)));
    chart
        .draw_series(std::iter::empty::<PathElement<(u32, f64)>>())?
        .label(format!("dashed: mean (clamped to {WORST_ERROR})"))
        .legend(|(x, y)| EmptyElement::at((x, y)) + PathElement::new([(0, 0), (8, 0)], BLACK.stroke_width(1)) + PathElement::new([(14, 0), (22, 0)], BLACK.stroke_width(1)));
    chart.configure_series_labels().position(SeriesLabelPosition::UpperRight).background_style(WHITE.mix(0.85)).border_style(BLACK).label_font((FONT, 14)).draw()?;
    root.present()?;
    Ok(())
}

/// Tick labels with only the decimals a value needs (`20`, `2.5`, `0.01`): plotters' default
/// prints `20.0`, and log ticks span decades.
fn short_number(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

fn draw_fit(path: &Path, step: &StepSummary) -> Result<()> {
    let size = fit_figure_size(step.best_fit.len());
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let (header, body) = root.split_vertically(FIT_HEADER_H);

    let title = format!("Step {} ({}): best network against the data over one gait cycle", step.step.roman(), step.label);
    header.draw(&Text::new(title, (12, 8), (FONT, 20).into_font().style(FontStyle::Bold)))?;
    draw_fit_key(&header, (12, 40))?;

    let cols = step.best_fit.len().clamp(1, FIT_COLUMNS);
    let rows = step.best_fit.len().div_ceil(FIT_COLUMNS).max(1);
    for (joint, area) in step.best_fit.iter().zip(body.split_evenly((rows, cols))) {
        draw_joint_panel(&area, joint)?;
    }
    root.present()?;
    Ok(())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn draw_fit_key(area: &Area<'_>, at: (i32, i32)) -> Result<()> {
    let font: TextStyle = (FONT, 14).into();
    let (mut x, y) = at;
    let items: [(&str, ShapeStyle); 3] =
        [("data mean", TARGET_COLOUR.stroke_width(2)), ("±1 SD between subjects", BAND_COLOUR.mix(0.6).filled()), ("CPG output", OUTPUT_COLOUR.stroke_width(2))];
    for (text, style) in items {
        if style.filled {
            area.draw(&Rectangle::new([(x, y - 5), (x + 24, y + 5)], style))?;
        } else {
            area.draw(&PathElement::new([(x, y), (x + 24, y)], style))?;
        }
        x += 30;
        let (w, _) = area.estimate_text_size(text, &font)?;
        area.draw(&Text::new(text, (x, y - 8), font.clone()))?;
        x += w as i32 + 24;
    }
    Ok(())
}

/// Points at phase k/n in percent of the cycle, sample 0 repeated at 100 % because the cycle is
/// periodic (without it every curve would stop one sample short of the right edge).
fn cycle_points(values: impl ExactSizeIterator<Item = f64> + Clone) -> Vec<(f64, f64)> {
    let n = values.len() as f64;
    values.clone().chain(values.take(1)).enumerate().map(|(k, v)| (100.0 * k as f64 / n, v)).collect()
}

fn draw_joint_panel(area: &Area<'_>, fit: &JointFit) -> Result<()> {
    let band = || fit.target_deg.iter().zip(&fit.sd_deg);
    let upper = cycle_points(band().map(|(m, sd)| m + sd));
    let lower = cycle_points(band().map(|(m, sd)| m - sd));
    let target = cycle_points(fit.target_deg.iter().copied());
    let output = cycle_points(fit.output_deg.iter().copied());

    let finite = |pts: &[(f64, f64)]| pts.iter().all(|p| p.1.is_finite());
    let (lo, hi) = [&upper, &lower, &target, &output]
        .into_iter()
        .flat_map(|pts| pts.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| (lo.min(y), hi.max(y)));
    let (y_lo, y_hi) = if lo.is_finite() && hi - lo > 1e-9 {
        let pad = 0.08 * (hi - lo);
        (lo - pad, hi + pad)
    } else if lo.is_finite() {
        (lo - 1.0, lo + 1.0)
    } else {
        (-1.0, 1.0)
    };

    let caption = format!("{}: RMS {:.1}° (SD {:.1}°)", fit.joint, fit.rms_deg, fit.mean_sd_deg);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 16))
        .margin(8)
        // Room for the last x tick label ("100"), which is centred on the right edge.
        .margin_right(16)
        .x_label_area_size(34)
        .y_label_area_size(44)
        .build_cartesian_2d(0f64..100f64, y_lo..y_hi)?;
    chart
        .configure_mesh()
        .x_desc("% of gait cycle")
        .y_desc("degrees")
        .x_labels(6)
        .y_labels(6)
        .axis_desc_style((FONT, 12))
        .label_style((FONT, 11))
        .x_label_formatter(&|v| short_number(*v))
        .y_label_formatter(&|v| short_number(*v))
        .draw()?;

    // A NaN vertex would be cast to pixel 0 and draw a spike, so a curve with one is left out.
    if finite(&upper) && finite(&lower) && !upper.is_empty() {
        let band: Vec<(f64, f64)> = upper.iter().chain(lower.iter().rev()).copied().collect();
        chart.draw_series(std::iter::once(Polygon::new(band, BAND_COLOUR.mix(0.5).filled())))?;
    }
    for (pts, colour) in [(&target, TARGET_COLOUR), (&output, OUTPUT_COLOUR)] {
        if finite(pts) {
            chart.draw_series(LineSeries::new(pts.iter().copied(), colour.stroke_width(2)))?;
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// report.md

fn render_markdown(input: &ReportInput<'_>, has_convergence: bool, fit_names: &[Option<String>]) -> Result<String, fmt::Error> {
    let mut md = String::new();
    writeln!(md, "# {}\n", input.title)?;
    writeln!(md, "Run id: `{}`\n", input.run_id)?;
    writeln!(md, "Command:\n\n{}", fenced("sh", input.command))?;

    write_staged_table(&mut md, input.steps)?;
    write_comparisons(&mut md, input.steps)?;
    write_final_joints(&mut md, input.steps)?;

    writeln!(md, "## Figures\n")?;
    if has_convergence {
        writeln!(md, "![Best (solid) and mean (dashed) error per generation of each staged step](convergence.png)\n")?;
    } else {
        writeln!(md, "No step recorded a logbook, so there is no convergence plot.\n")?;
    }
    for (step, name) in input.steps.iter().zip(fit_names) {
        let label = &step.label;
        match name {
            Some(name) => writeln!(md, "![Step {} (`{label}`): best network against the data mean ± SD]({name})\n", step.step.roman())?,
            None => writeln!(md, "Step `{label}` reported no per-joint fit.\n")?,
        }
    }

    write_run_summary(&mut md, input)?;

    writeln!(md, "## Configuration\n")?;
    writeln!(md, "<details>\n<summary>Experiment config (TOML)</summary>\n")?;
    writeln!(md, "{}", fenced("toml", input.config_toml))?;
    writeln!(md, "</details>")?;
    Ok(md)
}

fn write_staged_table(md: &mut String, steps: &[StepSummary]) -> fmt::Result {
    writeln!(md, "## Staged fit\n")?;
    if steps.is_empty() {
        return writeln!(md, "No staged step finished.\n");
    }
    writeln!(md, "| label | step | self-recurrent | leg links | generations | best error | elapsed (s) |")?;
    writeln!(md, "|---|---|---|---|---:|---:|---:|")?;
    for s in steps {
        writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:.4} | {:.1} |",
            cell(&s.label),
            s.step.roman(),
            yes_no(s.structure.self_recurrent),
            leg_links(s.structure.leg_links),
            s.generations,
            s.best_error,
            s.elapsed_s
        )?;
    }
    if steps.iter().any(|s| s.step == StepId::Whole && s.structure.symmetric_legs) {
        writeln!(md, "\nStep (v) held the legs mirrored (`cpg.symmetric_legs`, ours): each right-leg parameter also set its left mirror, as in step (iii); the paper's step (v) frees every parameter.")?;
    }
    for s in steps.iter().filter(|s| s.step == StepId::Walk) {
        if let Some(e) = s.seed_error {
            // E = 1 / (1 + mean trial credit), `biomim_ga::walking::score`.
            let credit = |e: f64| 1.0 / e - 1.0;
            writeln!(
                md,
                "\nStep (vi) started from `walk.seed_genome`: its error in generation 0 on this run's network was {e:.4} (a mean credit of {:.1} a trial: metres walked, 0.5 a second upright and 10 for ending upright, less the run's charges on heading, path and, if set, the knees' shape and range), the step's walker's {:.4} ({:.1}). A seed tuned on another network need not walk on this one.",
                credit(e),
                s.best_error,
                credit(s.best_error)
            )?;
        }
    }
    writeln!(md)
}

/// The first step of `step` whose structure satisfies `pick`, and the first whose doesn't.
/// Matched on the reported structure rather than on labels, because runs name the variants
/// differently (`i-self` vs `i`, `i` vs `i-noself`).
fn variants(steps: &[StepSummary], step: StepId, pick: fn(&Structure) -> bool) -> Option<(&StepSummary, &StepSummary)> {
    let of_step = || steps.iter().filter(move |s| s.step == step);
    let yes = of_step().find(|s| pick(&s.structure))?;
    let no = of_step().find(|s| !pick(&s.structure))?;
    Some((yes, no))
}

fn write_comparisons(md: &mut String, steps: &[StepSummary]) -> fmt::Result {
    let hips = variants(steps, StepId::Hips, |s| s.self_recurrent);
    let legs = variants(steps, StepId::OneLeg, |s| s.leg_links == LegLinks::Bidirectional);
    if hips.is_none() && legs.is_none() {
        return Ok(());
    }
    writeln!(md, "## Structure comparisons\n")?;
    if let Some((with, without)) = hips {
        write_comparison(md, "Step (i), self-recurrent connections", ("with", with), ("without", without))?;
    }
    if let Some((bi, uni)) = legs {
        write_comparison(md, "Step (ii), hip–knee–ankle links", ("bidirectional", bi), ("unidirectional", uni))?;
    }
    Ok(())
}

fn write_comparison(md: &mut String, what: &str, (a_name, a): (&str, &StepSummary), (b_name, b): (&str, &StepSummary)) -> fmt::Result {
    let (ea, eb) = (a.best_error, b.best_error);
    let verdict = match ea.partial_cmp(&eb) {
        Some(std::cmp::Ordering::Less) => format!("lower: {a_name}, by {:.4}", eb - ea),
        Some(std::cmp::Ordering::Greater) => format!("lower: {b_name}, by {:.4}", ea - eb),
        Some(std::cmp::Ordering::Equal) => "equal".to_owned(),
        None => "not comparable (an error is NaN)".to_owned(),
    };
    writeln!(md, "- {what}: {a_name} (`{}`) best error {ea:.4}, {b_name} (`{}`) best error {eb:.4}; {verdict}.", a.label, b.label)?;
    writeln!(md)
}

fn write_final_joints(md: &mut String, steps: &[StepSummary]) -> fmt::Result {
    // The last step that fitted joint angles (step (vi) tunes the walk and has no joint fits).
    let Some(last) = steps.iter().rev().find(|s| !s.best_fit.is_empty()).or(steps.last()) else {
        return Ok(());
    };
    writeln!(md, "## Final step (`{}`, step {}): per joint\n", last.label, last.step.roman())?;
    if last.best_fit.is_empty() {
        return writeln!(md, "The final step reported no per-joint fit.\n");
    }
    writeln!(md, "| joint | RMS error (deg) | data between-subject SD (deg) | RMS / SD | within SD |")?;
    writeln!(md, "|---|---:|---:|---:|---|")?;
    let mut outside = Vec::new();
    for j in &last.best_fit {
        let within = within_sd(j);
        if !within {
            outside.push(format!("`{}`", j.joint));
        }
        let ratio = if j.mean_sd_deg > 0.0 { format!("{:.2}", j.rms_deg / j.mean_sd_deg) } else { "n/a".to_owned() };
        writeln!(md, "| {} | {:.2} | {:.2} | {ratio} | {} |", cell(&j.joint), j.rms_deg, j.mean_sd_deg, yes_no(within))?;
    }
    let n = last.best_fit.len();
    let k = n - outside.len();
    writeln!(md)?;
    if outside.is_empty() {
        writeln!(md, "{k} of {n} joints are within their between-subject SD: the goal (all joints) is met.\n")
    } else {
        writeln!(
            md,
            "{k} of {n} joints are within their between-subject SD: the goal (all joints) is not met; \
             outside: {}.\n",
            outside.join(", ")
        )
    }
}

/// The project's criterion: the fit is as close to the mean as a typical subject is.
fn within_sd(j: &JointFit) -> bool {
    j.rms_deg.is_finite() && j.mean_sd_deg.is_finite() && j.rms_deg <= j.mean_sd_deg
}

fn write_run_summary(md: &mut String, input: &ReportInput<'_>) -> fmt::Result {
    let s = input.summary;
    writeln!(md, "## Run summary\n")?;
    writeln!(md, "- Final error: {:.4}", s.final_error)?;
    writeln!(md, "- Evaluations: {}", s.evaluations)?;
    writeln!(md, "- Elapsed: {:.1} s", s.elapsed_s)?;
    if s.elapsed_s > 0.0 {
        writeln!(md, "- Evaluations per second: {:.1}", s.evaluations as f64 / s.elapsed_s)?;
    } else {
        writeln!(md, "- Evaluations per second: n/a (no elapsed time)")?;
    }
    writeln!(md, "- Seed: {}", s.seed)?;
    if !s.steps.is_empty() {
        writeln!(md, "- Steps: {}", s.steps.join(", "))?;
    }
    if input.workers.is_empty() {
        writeln!(md, "- Workers: none recorded")?;
    } else {
        let names: Vec<String> = input.workers.iter().map(|w| format!("`{w}`")).collect();
        writeln!(md, "- Workers ({}): {}", names.len(), names.join(", "))?;
    }
    writeln!(md)
}

fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

fn leg_links(l: LegLinks) -> &'static str {
    match l {
        LegLinks::Unidirectional => "unidirectional",
        LegLinks::Bidirectional => "bidirectional",
    }
}

/// A table cell: a `|` in a label would otherwise split the cell.
fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

/// A code block whose fence is longer than any backtick run in `text`, so config or command
/// text can't close it early.
fn fenced(lang: &str, text: &str) -> String {
    let longest = text.split(|c| c != '`').map(str::len).max().unwrap_or(0);
    let fence = "`".repeat(longest.max(2) + 1);
    let body = text.trim_end_matches('\n');
    format!("{fence}{lang}\n{body}\n{fence}\n")
}
