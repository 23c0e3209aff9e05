//! What a figure shows, independent of how it is drawn: a [`Figure`] (title, axis labels,
//! [`Series`], reference lines, markers) and the [`Scale`] of each axis. The other parts of the
//! plot module read it; it reads none of them.

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SeriesStyle {
    /// A polyline through the points in order; a non-finite point breaks the line.
    #[default]
    Line,
    /// A filled dot at every point.
    Points,
    /// A polyline with a dot at every point (few points that matter one by one, e.g. the runs
    /// of a work-precision diagram).
    LinePoints,
}

/// How an axis maps values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    #[default]
    Linear,
    /// Base 10; only values `> 0` are shown.
    Log,
}

/// One named data series.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: SeriesStyle,
}

impl Series {
    /// A series drawn as a line.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, style: SeriesStyle::Line }
    }

    /// A series drawn as dots.
    pub fn points(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, style: SeriesStyle::Points }
    }

    /// A series drawn as a line with a dot at every point.
    pub fn line_points(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { name: name.into(), points, style: SeriesStyle::LinePoints }
    }
}

/// A 2-D figure: title, axis labels, series, reference lines and labelled markers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Figure {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Horizontal reference lines (e.g. y = 0), drawn thin and grey.
    /// They are part of the y range, so they are always visible.
    pub hlines: Vec<f64>,
    /// Labelled markers (e.g. "A" at the initial point), drawn as a dot with text.
    pub markers: Vec<(f64, f64, String)>,
    pub x_scale: Scale,
    pub y_scale: Scale,
}

impl Figure {
    /// An empty figure with the given title and axis labels.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Figure {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Figure::default()
        }
    }

    /// Both axes logarithmic.
    pub fn log_log(mut self) -> Self {
        self.x_scale = Scale::Log;
        self.y_scale = Scale::Log;
        self
    }

    /// The y axis logarithmic.
    pub fn log_y(mut self) -> Self {
        self.y_scale = Scale::Log;
        self
    }

    /// Whether `p` can be shown on the axes: finite, and `> 0` on a logarithmic axis.
    pub(crate) fn shows(&self, p: &(f64, f64)) -> bool {
        finite(p) && on_axis(self.x_scale, p.0) && on_axis(self.y_scale, p.1)
    }
}

/// Whether the finite value `v` can be shown on an axis of `scale`.
pub(crate) fn on_axis(scale: Scale, v: f64) -> bool {
    scale == Scale::Linear || v > 0.0
}

/// Whether both coordinates of `p` are finite.
pub(crate) fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}
