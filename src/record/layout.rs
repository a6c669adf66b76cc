//! The blueprint sent inside every recording, so the viewer opens on a
//! sensible layout: the plant large on top, the time series in a grid below.
//!
//! Rerun's Rust blueprint API cannot yet set view properties such as a 2D
//! view's visual bounds (its docs carry a TODO for it), and without them the
//! viewer fits the view to the first frame and cuts the plant off as soon as it
//! moves. So the blueprint is built with the API, captured as messages, and the
//! properties are appended to the same blueprint store, at the paths the Python
//! SDK uses (`view/<id>/<Archetype>`), before the activation command.

use rerun::blueprint::components::{PanelState, TextLogColumn};
use rerun::blueprint::datatypes::{TextLogColumn as Column, TextLogColumnKind};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal,
    SelectionPanel, Spatial2DView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::datatypes::{Range2D, TimeInt, TimeRange, TimeRangeBoundary};
use rerun::external::re_sdk_types::blueprint::archetypes::{
    TextLogColumns, TimeAxis, VisualBounds2D,
};
use rerun::log::LogMsg;
use rerun::{AsComponents, EntityPath, RecordingStreamBuilder, StoreKind};

use super::scene::Bounds;

/// What the recording contains, as far as the layout cares.
#[derive(Debug, Clone)]
pub(super) struct Layout {
    /// Training recording (learning curve views) or episode recording.
    pub training: bool,
    /// One time-series view per state dimension: (title, entity prefix).
    pub states: Vec<(String, EntityPath)>,
    /// Observations that are not a state dimension were logged under `obs/`.
    pub has_obs: bool,
    /// Action probabilities were logged.
    pub has_probs: bool,
    /// A VQC readout was logged.
    pub has_readout: bool,
    /// World-space region the plant view must show (y up).
    pub bounds: Bounds,
    /// Control period: playback runs at 1/dt frames per second, i.e. in real time.
    pub dt: f64,
}

/// View properties to append: (view path, property name, value).
type Props = Vec<(EntityPath, &'static str, Box<dyn AsComponents>)>;

/// Converts a view into a layout item and returns the path its properties live under.
fn item(view: impl Into<ContainerLike>) -> (ContainerLike, EntityPath) {
    let c = view.into();
    let p = match &c {
        ContainerLike::View(v) => v.blueprint_path(),
        _ => unreachable!("views convert to ContainerLike::View"),
    };
    (c, p)
}

/// A per-step series view. In a training recording the recorded episodes sit
/// far apart on `step`, so these views show a window around the time cursor.
fn step_series(
    props: &mut Props,
    training: bool,
    view: TimeSeriesView,
) -> ContainerLike {
    let (c, p) = item(view);
    if training {
        props.push((
            p,
            "TimeAxis",
            Box::new(TimeAxis::new().with_view_range(TimeRange {
                start: TimeRangeBoundary::CursorRelative(TimeInt(-300)),
                end: TimeRangeBoundary::CursorRelative(TimeInt(300)),
            })),
        ));
    }
    c
}

/// The blueprint messages for `layout`, to be written before the recording data.
pub(super) fn messages(app_id: &'static str, layout: &Layout) -> anyhow::Result<Vec<LogMsg>> {
    let mut props: Props = Vec::new();
    let t = layout.training;
    let (plant, plant_view) = item(
        Spatial2DView::new("plant")
            .with_origin("/")
            .with_contents(["/plant/**"]),
    );
    // The plant entity mirrors y, so the view's y range is the negated world range.
    let b = layout.bounds;
    props.push((
        plant_view,
        "VisualBounds2D",
        Box::new(VisualBounds2D::new(Range2D {
            x_range: [b.min[0], b.max[0]].into(),
            y_range: [-b.max[1], -b.min[1]].into(),
        })),
    ));

    let series = |title: &str, origin: &str| TimeSeriesView::new(title).with_origin(origin);
    let mut grid: Vec<ContainerLike> = Vec::new();
    for (title, p) in &layout.states {
        grid.push(step_series(&mut props, t, series(title, &p.to_string())));
    }
    if layout.has_obs {
        grid.push(step_series(&mut props, t, series("other observations", "/obs")));
    }
    let action = if layout.has_probs {
        TimeSeriesView::new("action, π(a|s)").with_contents(["/action", "/action_prob/**"])
    } else {
        series("action", "/action")
    };
    grid.push(step_series(&mut props, t, action));
    grid.push(step_series(&mut props, t, series("reward", "/reward")));
    grid.push(step_series(
        &mut props,
        t,
        series("return (cumulative)", "/return"),
    ));
    if layout.has_readout {
        grid.push(step_series(&mut props, t, series("VQC readout", "/readout")));
    }
    let (log, log_view) = item(TextLogView::new("episodes").with_origin("/log"));
    let column = |kind, visible: bool| {
        TextLogColumn(Column {
            visible: visible.into(),
            kind,
        })
    };
    props.push((
        log_view,
        "TextLogColumns",
        Box::new(TextLogColumns::new().with_text_log_columns([
            column(TextLogColumnKind::EntityPath, false),
            column(TextLogColumnKind::LogLevel, false),
            column(TextLogColumnKind::Body, true),
        ])),
    ));

    let root: ContainerLike = if t {
        let curves = Grid::new([
            TimeSeriesView::new("return per episode, MA(10)")
                .with_contents(["/train/return", "/train/return_ma10"])
                .into(),
            series("loss", "/train/loss").into(),
            series("gradient norm (before clipping)", "/train/grad_norm").into(),
            series("learning rate", "/train/lr").into(),
        ])
        .with_grid_columns(2);
        grid.push(log);
        Vertical::new([
            Horizontal::new([plant, curves.into()])
                .with_column_shares([3.0, 2.0])
                .into(),
            Grid::new(grid).with_grid_columns(4).into(),
        ])
        .with_row_shares([3.0, 2.0])
        .into()
    } else {
        Vertical::new([
            Horizontal::new([plant, log])
                .with_column_shares([3.0, 1.0])
                .into(),
            Grid::new(grid).with_grid_columns(4).into(),
        ])
        .with_row_shares([3.0, 2.0])
        .into()
    };
    let bp = Blueprint::new(root)
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_timeline("step")
                .with_fps(1.0 / layout.dt)
                .with_state(PanelState::Collapsed),
        );

    // Capture the blueprint's messages through a throwaway in-memory stream.
    let (tmp, storage) = RecordingStreamBuilder::new(app_id)
        .send_properties(false)
        .memory()?;
    bp.send(
        &tmp,
        BlueprintActivation {
            make_active: true,
            make_default: true,
        },
    )?;
    let mut body = Vec::new();
    let mut activation = None;
    for m in storage.take() {
        match m {
            LogMsg::BlueprintActivationCommand(_) => activation = Some(m),
            m if m.store_id().kind() == StoreKind::Blueprint => body.push(m),
            _ => {}
        }
    }
    drop(tmp);
    let Some(activation) = activation else {
        anyhow::bail!("the Rerun blueprint API produced no activation command");
    };

    // Append the view properties to the same blueprint store.
    let (extra, storage) = RecordingStreamBuilder::from_store_id(activation.store_id())
        .send_properties(false)
        .memory()?;
    extra.set_log_time_enabled(false);
    extra.set_log_tick_enabled(false);
    extra.set_time_sequence("blueprint", 0);
    for (view, name, value) in &props {
        extra.log(format!("{view}/{name}"), value.as_ref())?;
    }
    body.extend(
        storage
            .take()
            .into_iter()
            .filter(|m| !matches!(m, LogMsg::SetStoreInfo(_))),
    );
    drop(extra);
    body.push(activation);
    Ok(body)
}
