//! The blueprint written at the start of every recording, so the viewer opens
//! on a sensible layout: the plant large on top, the time series in a grid below.
//!
//! It is written as blueprint chunks directly, at the entity paths the Rerun
//! SDKs use (`view/<id>`, `view/<id>/ViewContents`, `view/<id>/<Property>`,
//! `container/<id>`, `viewport`, the panels), because the Rust blueprint API
//! cannot yet set view properties: without the 2D view's `VisualBounds2D` the
//! viewer fits the view to the first frame and cuts the plant off as soon as
//! it moves.

use rerun::blueprint::components::{
    ColumnShare, ContainerKind, GridColumns, IncludedContent, PanelState, QueryExpression,
    RootContainer, RowShare, TextLogColumn, ViewClass,
};
use rerun::blueprint::datatypes::{TextLogColumn as Column, TextLogColumnKind};
use rerun::components::Name;
use rerun::datatypes::{Float32, Range2D, TimeInt, TimeRange, TimeRangeBoundary, UInt32, Uuid};
use rerun::external::re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, PanelBlueprint, TextLogColumns, TimeAxis, TimePanelBlueprint,
    ViewBlueprint, ViewContents, ViewportBlueprint, VisualBounds2D,
};
use rerun::external::re_sdk_types::blueprint::components::{Fps, TimelineName};
use rerun::log::{LogMsg, RowId};
use rerun::time::{TimePoint, Timeline};
use rerun::{AsComponents, EntityPath, StoreKind};

use super::scene::Bounds;
use super::store::Store;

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
    /// Applied actuator levels were logged (`actuator/<name>`).
    pub has_actuators: bool,
    /// Constraint violations were logged (`constraint/violated`).
    pub has_constraints: bool,
    /// World-space region the plant view must show (y up).
    pub bounds: Bounds,
    /// Control period: playback runs at 1/dt frames per second, i.e. in real time.
    pub dt: f64,
}

/// A view or container of the layout tree.
enum Node {
    View {
        id: [u8; 16],
        class: &'static str,
        name: String,
        origin: String,
        contents: Vec<String>,
        props: Vec<(&'static str, Box<dyn AsComponents>)>,
    },
    Container {
        id: [u8; 16],
        kind: ContainerKind,
        children: Vec<Node>,
        shares: Vec<f32>,
        grid_columns: Option<u32>,
    },
}

fn new_id() -> [u8; 16] {
    RowId::new().as_tuid().as_bytes()
}

fn hyphenated(b: &[u8; 16]) -> String {
    let h: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!(
        "{}-{}-{}-{}-{}",
        &h[0..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..32]
    )
}

fn view(class: &'static str, name: &str, origin: &str, contents: &[&str]) -> Node {
    Node::View {
        id: new_id(),
        class,
        name: name.into(),
        origin: origin.into(),
        contents: contents.iter().map(|c| c.to_string()).collect(),
        props: Vec::new(),
    }
}

fn container(kind: ContainerKind, children: Vec<Node>, shares: &[f32]) -> Node {
    Node::Container {
        id: new_id(),
        kind,
        children,
        shares: shares.to_vec(),
        grid_columns: None,
    }
}

fn grid(children: Vec<Node>, columns: u32) -> Node {
    Node::Container {
        id: new_id(),
        kind: ContainerKind::Grid,
        children,
        shares: Vec::new(),
        grid_columns: Some(columns),
    }
}

impl Node {
    fn path(&self) -> String {
        match self {
            Node::View { id, .. } => format!("view/{}", hyphenated(id)),
            Node::Container { id, .. } => format!("container/{}", hyphenated(id)),
        }
    }

    fn with_prop(mut self, name: &'static str, value: impl AsComponents + 'static) -> Self {
        if let Node::View { props, .. } = &mut self {
            props.push((name, Box::new(value)));
        }
        self
    }

    fn log(&self, bp: &mut Store, t: &TimePoint) -> anyhow::Result<()> {
        let path = self.path();
        match self {
            Node::View {
                class,
                name,
                origin,
                contents,
                props,
                ..
            } => {
                let q =
                    ViewContents::new(contents.iter().map(|c| QueryExpression(c.clone().into())));
                bp.rows(format!("{path}/ViewContents"), [(t.clone(), &q as _)])?;
                let v = ViewBlueprint::new(ViewClass((*class).into()))
                    .with_display_name(Name(name.clone().into()))
                    .with_space_origin(origin.clone());
                bp.rows(path.clone(), [(t.clone(), &v as _)])?;
                for (prop, value) in props {
                    bp.rows(format!("{path}/{prop}"), [(t.clone(), value.as_ref())])?;
                }
            }
            Node::Container {
                kind,
                children,
                shares,
                grid_columns,
                ..
            } => {
                for c in children {
                    c.log(bp, t)?;
                }
                let mut c = ContainerBlueprint::new(*kind)
                    .with_contents(children.iter().map(|c| IncludedContent(c.path().into())));
                if !shares.is_empty() {
                    c = match kind {
                        ContainerKind::Horizontal => {
                            c.with_col_shares(shares.iter().map(|s| ColumnShare(Float32(*s))))
                        }
                        _ => c.with_row_shares(shares.iter().map(|s| RowShare(Float32(*s)))),
                    };
                }
                if let Some(n) = grid_columns {
                    c = c.with_grid_columns(GridColumns(UInt32(*n)));
                }
                bp.rows(path, [(t.clone(), &c as _)])?;
            }
        }
        Ok(())
    }
}

/// A per-step series view. In a training recording the recorded episodes sit
/// far apart on `step`, so these views show a window around the time cursor.
fn step_series(training: bool, name: &str, origin: &str, contents: &[&str]) -> Node {
    let v = view("TimeSeries", name, origin, contents);
    if !training {
        return v;
    }
    v.with_prop(
        "TimeAxis",
        TimeAxis::new().with_view_range(TimeRange {
            start: TimeRangeBoundary::CursorRelative(TimeInt(-300)),
            end: TimeRangeBoundary::CursorRelative(TimeInt(300)),
        }),
    )
}

/// The blueprint store for `layout`, activated: to be written before the recording data.
pub(super) fn messages(app_id: &'static str, layout: &Layout) -> anyhow::Result<Vec<LogMsg>> {
    let tr = layout.training;
    // The plant entity mirrors y, so the view's y range is the negated world range.
    let b = layout.bounds;
    let plant = view("2D", "plant", "/", &["/plant/**"]).with_prop(
        "VisualBounds2D",
        VisualBounds2D::new(Range2D {
            x_range: [b.min[0], b.max[0]].into(),
            y_range: [-b.max[1], -b.min[1]].into(),
        }),
    );
    let mut cells: Vec<Node> = Vec::new();
    for (title, p) in &layout.states {
        let origin = p.to_string();
        cells.push(step_series(tr, title, &origin, &["$origin/**"]));
    }
    if layout.has_obs {
        cells.push(step_series(
            tr,
            "other observations",
            "/obs",
            &["$origin/**"],
        ));
    }
    cells.push(if layout.has_probs {
        step_series(tr, "action, π(a|s)", "/", &["/action", "/action_prob/**"])
    } else {
        step_series(tr, "action", "/action", &["$origin/**"])
    });
    cells.push(step_series(tr, "reward", "/reward", &["$origin/**"]));
    cells.push(step_series(
        tr,
        "return (cumulative)",
        "/return",
        &["$origin/**"],
    ));
    if layout.has_readout {
        cells.push(step_series(tr, "VQC readout", "/readout", &["$origin/**"]));
    }
    if layout.has_actuators {
        cells.push(step_series(
            tr,
            "applied actuator levels",
            "/actuator",
            &["$origin/**"],
        ));
    }
    if layout.has_constraints {
        cells.push(step_series(
            tr,
            "constraint violated",
            "/constraint",
            &["$origin/**"],
        ));
    }
    let column = |kind, visible: bool| {
        TextLogColumn(Column {
            visible: visible.into(),
            kind,
        })
    };
    let log = view("TextLog", "episodes", "/log", &["$origin/**"]).with_prop(
        "TextLogColumns",
        TextLogColumns::new().with_text_log_columns([
            column(TextLogColumnKind::EntityPath, false),
            column(TextLogColumnKind::LogLevel, false),
            column(TextLogColumnKind::Body, true),
        ]),
    );
    let root = if tr {
        let curves = grid(
            vec![
                view(
                    "TimeSeries",
                    "return per episode, MA(10)",
                    "/",
                    &["/train/return", "/train/return_ma10"],
                ),
                view("TimeSeries", "loss", "/train/loss", &["$origin/**"]),
                view(
                    "TimeSeries",
                    "gradient norm (before clipping)",
                    "/train/grad_norm",
                    &["$origin/**"],
                ),
                view("TimeSeries", "learning rate", "/train/lr", &["$origin/**"]),
            ],
            2,
        );
        cells.push(log);
        container(
            ContainerKind::Vertical,
            vec![
                container(ContainerKind::Horizontal, vec![plant, curves], &[3.0, 2.0]),
                grid(cells, 4),
            ],
            &[3.0, 2.0],
        )
    } else {
        container(
            ContainerKind::Vertical,
            vec![
                container(ContainerKind::Horizontal, vec![plant, log], &[3.0, 1.0]),
                grid(cells, 4),
            ],
            &[3.0, 2.0],
        )
    };

    let mut bp = Store::new(StoreKind::Blueprint, app_id);
    let t = TimePoint::default().with(Timeline::new_sequence("blueprint"), 0);
    root.log(&mut bp, &t)?;
    let Node::Container { id, .. } = &root else {
        unreachable!("the root is a container")
    };
    let viewport = ViewportBlueprint::new().with_root_container(RootContainer(Uuid { bytes: *id }));
    bp.rows("viewport", [(t.clone(), &viewport as _)])?;
    let collapsed = PanelBlueprint::new().with_state(PanelState::Collapsed);
    bp.rows("blueprint_panel", [(t.clone(), &collapsed as _)])?;
    bp.rows("selection_panel", [(t.clone(), &collapsed as _)])?;
    let time = TimePanelBlueprint::new()
        .with_state(PanelState::Collapsed)
        .with_timeline(TimelineName("step".into()))
        .with_fps(Fps((1.0 / layout.dt).into()));
    bp.rows("time_panel", [(t, &time as _)])?;
    Ok(bp.into_messages(true))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_print_as_uuids() {
        let s = hyphenated(&[0xab; 16]);
        assert_eq!(s, "abababab-abab-abab-abab-abababababab");
        assert_ne!(new_id(), new_id());
    }
}
