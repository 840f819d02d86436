//! `report`: figures (PNG and SVG) and an `index.html` summary from a results bag
//! written by `replay` (ideally with `--with-nominal`). The states' `error_model`
//! decides what is drawn.
//!
//! The paper's model, per channel: the tilt `delta` and its estimates (estimator and plain nominal filter,
//! the paper's Figs. 3 and 5); the estimation error with its +-3 sigma band (Figs. 4
//! and 6) when `/sim/truth` is present, else the normalised innovations; the
//! identified `tau_w` and `sigma_w` with their 95 % intervals; the GLR and block-NIS
//! statistics with their thresholds and the health level over time.
//!
//! The coupled model (`coupled.rs`): what it estimates, with +-3 sigma bands: tilt
//! east and north and azimuth, velocity and latitude errors, the aid latency, the gyro
//! drifts and accelerometer errors (and turn-on biases when the states carry them), the
//! identified drift model, the health statistics and levels; the true values where the
//! strapdown simulator's `/sim/truth` carries them; one line per thing the bag lacks.
//!
//! Statistics use every message; only drawing is decimated (min and max per pixel
//! column), so a many-hour bag draws in about a second. Text is drawn with DejaVu Sans
//! shipped in the `dejavu` crate: no system fonts are needed.

mod coupled;
mod data;
mod figures;
pub(crate) mod html;
mod html_coupled;
pub(crate) mod plot;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;

use crate::io::bag::BagError;
use data::{Data, Model};
use figures::Fig;
use plot::{DrawResult, draw_levels, draw_panel, scaled};

pub use plot::decimate;

/// Radians to arc seconds.
pub(super) const ARCSEC_PER_RAD: f64 = 180.0 / std::f64::consts::PI * 3600.0;
/// Figure size, px.
pub(super) const SIZE: (u32, u32) = (1400, 800);
/// Plot columns that decimation keeps per figure panel (about the pixel width).
pub(super) const COLUMNS: usize = 1400;
/// Font family registered for the bitmap backend.
pub(crate) const FONT: &str = "sans-serif";
/// Channel names.
pub(super) use crate::estimation::estimator::AXES;

/// Errors of [`report`].
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The results bag cannot be read.
    #[error("cannot read results bag: {0}")]
    Open(BagError),
    /// The bag has no `/ins_health/state` message.
    #[error(
        "{file}: no decodable /ins_health/state message; is this the output of `ins-health replay`? \
         Run `ins-health replay INPUT --output RESULTS --with-nominal` first"
    )]
    NoStates {
        /// The bag.
        file: PathBuf,
    },
    /// The output cannot be written.
    #[error("cannot write {path}: {message}")]
    Write {
        /// File or directory.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl ReportError {
    /// Process exit code: 1 for an unreadable or unsuitable bag, 3 when the output
    /// cannot be written.
    pub fn exit_code(&self) -> u8 {
        match self {
            ReportError::Open(_) | ReportError::NoStates { .. } => 1,
            ReportError::Write { .. } => 3,
        }
    }
}

/// What [`report`] wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReportSummary {
    /// The `index.html`.
    pub index: PathBuf,
    /// Every figure written (PNG and SVG).
    pub figures: Vec<PathBuf>,
    /// State messages used.
    pub states: usize,
    /// Nominal filter messages used.
    pub nominal: usize,
    /// Truth messages used.
    pub truth: usize,
    /// Undecodable messages skipped.
    pub skipped: usize,
    /// The states' error model: `"paper"` or `"coupled"`.
    pub error_model: &'static str,
    /// What the bag lacks and the report therefore does not draw, one line each
    /// (coupled model; the paper's report says it on its page as before).
    pub lacks: Vec<String>,
    /// Wall time, s.
    pub elapsed_s: f64,
}

fn draw_fig<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &Data,
    fig: Fig,
    k: usize,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (xl, ts) = d.time_unit();
    let x_max = d.t.last().copied().unwrap_or(1.0) / ts;
    let panels = fig.panels(d, k);
    if fig == Fig::Stats {
        let (top, bottom) = root.split_vertically(SIZE.1 * 3 / 4);
        let halves = top.split_evenly((1, 2));
        for (a, p) in halves.iter().zip(&panels) {
            draw_panel(a, p, x_max)?;
        }
        let t = scaled(&d.t, ts);
        draw_levels(&bottom, &t, &d.ch[k].level, x_max, xl)?;
    } else {
        let halves = root.split_evenly((1, 2));
        for (a, p) in halves.iter().zip(&panels) {
            draw_panel(a, p, x_max)?;
        }
    }
    root.present()
}

pub(crate) fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is shipped in the `dejavu` crate and known to parse.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

/// A figure drawn into an RGB buffer and written as an 8-bit RGB PNG. (plotters'
/// own PNG writer pulls in the `image` crate and its decoders, a tenth of a first
/// build; the `png` crate is all a figure needs.)
pub(crate) fn png_file<F>(path: &Path, (w, h): (u32, u32), draw: F) -> Result<(), String>
where
    F: FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), String>,
{
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut png = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    png.set_color(png::ColorType::Rgb);
    png.set_depth(png::BitDepth::Eight);
    let mut writer = png.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(&rgb).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())
}

fn render(d: &Data, fig: Fig, k: usize, dir: &Path) -> Result<[PathBuf; 2], ReportError> {
    let stem = fig.stem(k);
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    let err = |p: &Path, e: String| ReportError::Write {
        path: p.to_path_buf(),
        message: e,
    };
    png_file(&png, SIZE, |root| {
        draw_fig(root, d, fig, k).map_err(|e| e.to_string())
    })
    .map_err(|e| err(&png, e))?;
    {
        let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
        draw_fig(&root, d, fig, k).map_err(|e| err(&svg, e.to_string()))?;
    }
    Ok([png, svg])
}

fn render_coupled(d: &Data, f: &coupled::Figure, dir: &Path) -> Result<[PathBuf; 2], ReportError> {
    let png = dir.join(format!("{}.png", f.stem));
    let svg = dir.join(format!("{}.svg", f.stem));
    let err = |p: &Path, e: String| ReportError::Write {
        path: p.to_path_buf(),
        message: e,
    };
    let size = f.size();
    png_file(&png, size, |root| {
        coupled::draw_figure(root, d, f).map_err(|e| e.to_string())
    })
    .map_err(|e| err(&png, e))?;
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        coupled::draw_figure(&root, d, f).map_err(|e| err(&svg, e.to_string()))?;
    }
    Ok([png, svg])
}

/// Writes the report of the results bag `results` into `dir` (created if missing):
/// `index.html` and the figures as PNG and SVG: per channel for the paper's model, per
/// group of states for the coupled model.
///
/// # Errors
/// [`ReportError::Open`] when the bag cannot be read, [`ReportError::NoStates`] when it
/// has no `/ins_health/state` message, [`ReportError::Write`] when a file cannot be
/// written.
pub fn report(results: &Path, dir: &Path) -> Result<ReportSummary, ReportError> {
    let started = std::time::Instant::now();
    let d = Data::load(results)?;
    std::fs::create_dir_all(dir).map_err(|e| ReportError::Write {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    register_font();
    let title = results.display().to_string();
    let (files, html, lacks) = match d.model {
        Model::Paper => {
            let jobs: Vec<(Fig, usize)> = (0..2).flat_map(|k| Fig::ALL.map(|f| (f, k))).collect();
            let files: Vec<[PathBuf; 2]> = jobs
                .par_iter()
                .map(|&(f, k)| render(&d, f, k, dir))
                .collect::<Result<_, _>>()?;
            (files, html::index_html(&d, &title), Vec::new())
        }
        Model::Coupled => {
            let r = coupled::build(&d);
            let files: Vec<[PathBuf; 2]> = r
                .figures
                .par_iter()
                .map(|f| render_coupled(&d, f, dir))
                .collect::<Result<_, _>>()?;
            let html = html_coupled::index_html(&d, &r, &title);
            (files, html, r.lacks.into_iter().map(|(_, l)| l).collect())
        }
    };
    let index = dir.join("index.html");
    // The page script has no '<' or '&', so the page is well-formed XML too.
    std::fs::write(&index, html).map_err(|e| ReportError::Write {
        path: index.clone(),
        message: e.to_string(),
    })?;
    Ok(ReportSummary {
        index,
        figures: files.into_iter().flatten().collect(),
        states: d.t.len(),
        nominal: d.nominal_count,
        truth: d.truth_count,
        skipped: d.skipped,
        error_model: match d.model {
            Model::Paper => "paper",
            Model::Coupled => "coupled",
        },
        lacks,
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}
