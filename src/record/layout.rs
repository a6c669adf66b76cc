//! The blueprint sent inside every recording, so the viewer opens on a
//! sensible layout: the plant large on top, the time series in a grid below.
//!
//! Rerun's Rust blueprint API cannot yet set a 2D view's visual bounds (its
//! docs carry a TODO for it), and without them the viewer fits the view to the
//! first frame and cuts the plant off as soon as it moves. So the blueprint is
//! built with the API, captured as messages, and the `VisualBounds2D` property
//! of the plant view is appended to the same blueprint store before the
//! activation command.

use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal,
    SelectionPanel, Spatial2DView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::external::re_sdk_types::blueprint::archetypes::VisualBounds2D;
use rerun::external::re_sdk_types::datatypes::Range2D;
use rerun::log::LogMsg;
use rerun::{EntityPath, RecordingStreamBuilder, StoreKind};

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
}

fn series(title: &str, origin: &str) -> ContainerLike {
    TimeSeriesView::new(title).with_origin(origin).into()
}

/// The blueprint messages for `layout`, to be written before the recording data.
pub(super) fn messages(app_id: &'static str, layout: &Layout) -> anyhow::Result<Vec<LogMsg>> {
    let plant: ContainerLike = Spatial2DView::new("plant")
        .with_origin("/")
        .with_contents(["/plant/**"])
        .into();
    let plant_view = match &plant {
        ContainerLike::View(v) => v.blueprint_path(),
        _ => unreachable!("a Spatial2DView converts to ContainerLike::View"),
    };

    let mut grid: Vec<ContainerLike> = layout
        .states
        .iter()
        .map(|(title, p)| series(title, &p.to_string()))
        .collect();
    if layout.has_obs {
        grid.push(series("other observations", "/obs"));
    }
    grid.push(if layout.has_probs {
        TimeSeriesView::new("action, π(a|s)")
            .with_contents(["/action", "/action_prob/**"])
            .into()
    } else {
        series("action", "/action")
    });
    grid.push(series("reward", "/reward"));
    grid.push(series("return (cumulative)", "/return"));
    if layout.has_readout {
        grid.push(series("VQC readout ⟨O⟩", "/readout"));
    }
    let log: ContainerLike = TextLogView::new("episodes").with_origin("/log").into();

    let root: ContainerLike = if layout.training {
        let curves = Grid::new([
            TimeSeriesView::new("return per episode, MA(10)")
                .with_contents(["/train/return", "/train/return_ma10"])
                .into(),
            series("loss", "/train/loss"),
            series("gradient norm (before clipping)", "/train/grad_norm"),
            series("learning rate", "/train/lr"),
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
                .with_column_shares([4.0, 1.0])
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

    // Append the plant view's visual bounds to the same blueprint store.
    let (extra, storage) = RecordingStreamBuilder::from_store_id(activation.store_id())
        .send_properties(false)
        .memory()?;
    extra.set_time_sequence("blueprint", 0);
    // The plant entity mirrors y, so the view's y range is the negated world range.
    let b = layout.bounds;
    extra.log(
        format!("{plant_view}/VisualBounds2D"),
        &VisualBounds2D::new(Range2D {
            x_range: [b.min[0], b.max[0]].into(),
            y_range: [-b.max[1], -b.min[1]].into(),
        }),
    )?;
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
