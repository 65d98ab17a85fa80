//! SVG plots: log-log spectra, time series, space-time heat maps, scatter plots with error bars.
//!
//! Data in, SVG text out; nothing here knows about experiments. Each function takes a plain
//! description struct (with a `Default` so callers set only what they need) and returns the SVG
//! document as a `String`, which `RunContext::write_svg` writes atomically. Drawing uses plotters'
//! SVG backend with plain `<text>` elements in the generic `sans-serif` family, so no font files
//! are needed and the text stays selectable.
//!
//! Conventions that make the plots read well:
//! - logarithmic axes are drawn in `log10` space with ticks at whole decades labelled `10⁻³`,
//!   faint minor grid lines at 2..9 times a decade, and sub-decade ticks when the range is narrow;
//!   linear axes get 1-2-5 ticks, with `×10ⁿ` labels for large or tiny magnitudes;
//! - values a log axis cannot show (zero, negative) and non-finite values are skipped, and a
//!   line is broken where they occur rather than drawn across the gap;
//! - long series are thinned to a min/max envelope per horizontal pixel (spikes survive), so a
//!   series of millions of samples gives an SVG of a few hundred kB at most;
//! - the legend goes into the corner of the plot holding the fewest data points.
//!
//! Heat maps draw one rectangle per cell: keep `nx * ny` below about 50 000 (bin coarser in time
//! for long runs).

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::error::{ExperimentError, Result};
use super::result::{format_number, value_with_error};

mod axes;
mod draw;
mod grains;
mod heat_map;
mod scatter;
mod spectrum;
mod time_series;

use axes::*;
use draw::*;

pub use grains::*;
pub use heat_map::*;
pub use scatter::*;
pub use spectrum::*;
pub use time_series::*;

/// The series colours, in order (colour-blind-friendly Tableau-like palette).
pub const PALETTE: [(u8, u8, u8); 8] = [
    (0x1f, 0x77, 0xb4),
    (0xd6, 0x27, 0x28),
    (0x2c, 0xa0, 0x2c),
    (0xff, 0x7f, 0x0e),
    (0x94, 0x67, 0xbd),
    (0x8c, 0x56, 0x4b),
    (0xe3, 0x77, 0xc2),
    (0x17, 0xbe, 0xcf),
];

/// The default size of a plot in SVG pixels.
pub const DEFAULT_SIZE: (u32, u32) = (820, 540);

const FONT: &str = "sans-serif";

fn colour(i: usize) -> RGBColor {
    let (r, g, b) = PALETTE[i % PALETTE.len()];
    RGBColor(r, g, b)
}

/// Linear or base-10 logarithmic axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    /// Linear.
    #[default]
    Linear,
    /// Base-10 logarithmic; non-positive values are not drawn.
    Log,
}

/// One axis: its label (with unit), scale and optional fixed range.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Axis {
    /// The label including the unit, e.g. `f [1/sqrt(d/g)]`.
    pub label: String,
    /// Linear or log.
    pub scale: Scale,
    /// A fixed range in data units; `None` fits the data (with a small margin).
    pub range: Option<(f64, f64)>,
}

impl Axis {
    /// A linear axis with automatic range.
    pub fn linear(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            scale: Scale::Linear,
            range: None,
        }
    }

    /// A log axis with automatic range.
    pub fn log(label: impl Into<String>) -> Self {
        Axis {
            label: label.into(),
            scale: Scale::Log,
            range: None,
        }
    }

    /// Fixes the range (builder).
    pub fn with_range(mut self, lo: f64, hi: f64) -> Self {
        self.range = Some((lo, hi));
        self
    }
}

/// A horizontal reference line (e.g. `alpha = -1`).
#[derive(Debug, Clone, PartialEq)]
pub struct HLine {
    /// Its height in data units.
    pub y: f64,
    /// Its legend entry, if any.
    pub label: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_plots_do_not_fail() {
        assert!(spectrum_svg(&SpectrumPlot::default()).is_ok());
        assert!(time_series_svg(&TimeSeriesPlot::default()).is_ok());
        assert!(scatter_svg(&ScatterPlot::default()).is_ok());
    }
}

/// Helpers for the charts' tests: reading numbers back out of an SVG.
#[cfg(test)]
mod test_util {
    pub(super) fn count(svg: &str, needle: &str) -> usize {
        svg.matches(needle).count()
    }

    /// The x of the `<text>` element whose content starts with `label`.
    pub(super) fn text_x(svg: &str, label: &str) -> f64 {
        let at = svg.find(label).expect("label in the SVG");
        let open = svg[..at].rfind("<text").expect("inside a <text>");
        let attrs = &svg[open..at];
        let x = attrs.split("x=\"").nth(1).expect("an x attribute");
        x[..x.find('"').unwrap()].parse().unwrap()
    }

    /// The SVG's width attribute.
    pub(super) fn svg_width(svg: &str) -> f64 {
        let w = svg.split("width=\"").nth(1).expect("a width");
        w[..w.find('"').unwrap()].parse().unwrap()
    }
}
