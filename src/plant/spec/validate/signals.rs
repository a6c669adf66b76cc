//! Validation of the signals: the state vector, the observation and the
//! termination conditions.

use super::Ctx;
use crate::plant::model::{
    Actuator, Body, Joint, ObsFn, Observation, Quantity, Signal, State, StateSource, Termination,
};
use crate::plant::spec::SpecError;
use crate::plant::spec::schema::{PlantFile, TerminationSpec};

impl Ctx<'_> {
    /// `[[state]]`: at least one; each reads exactly one joint (position,
    /// velocity) or body (x, y, angle, vx, vy, omega); init ranges ordered;
    /// process noise non-negative and on rates only; names unique.
    pub(super) fn states(
        &self,
        f: &PlantFile,
        bodies: &[Body],
        joints: &[Joint],
    ) -> Result<Vec<State>, SpecError> {
        if f.state.get_ref().is_empty() {
            return Err(self.err(
                f.state.span(),
                "the state vector is empty: declare at least one `[[state]]`",
            ));
        }
        let body_names: Vec<String> = bodies.iter().map(|b| b.name.clone()).collect();
        let mut out: Vec<State> = Vec::new();
        for s in f.state.get_ref() {
            let name = s.name.get_ref();
            let q = *s.quantity.get_ref();
            let source = match (&s.joint, &s.body) {
                (Some(j), None) => {
                    let Some(i) = joints.iter().position(|x| &x.name == j.get_ref()) else {
                        return Err(self.err(j.span(), format!("field `joint` of state `{name}` refers to joint `{}`, which is not declared", j.get_ref())));
                    };
                    if !matches!(q, Quantity::Position | Quantity::Velocity) {
                        return Err(self.err(
                            s.quantity.span(),
                            format!(
                                "state `{name}`: a joint has quantities `position` and `velocity`"
                            ),
                        ));
                    }
                    StateSource::Joint(i)
                }
                (None, Some(b)) => {
                    let i = self.body_index(&body_names, b).map_err(|e| SpecError {
                        message: format!("field `body` of state `{name}` {}", e.message),
                        ..e
                    })?;
                    if matches!(q, Quantity::Position | Quantity::Velocity) {
                        return Err(self.err(
                            s.quantity.span(),
                            format!(
                                "state `{name}`: a body has quantities x, y, angle, vx, vy, omega"
                            ),
                        ));
                    }
                    StateSource::Body(i)
                }
                _ => {
                    return Err(self.err(
                        s.name.span(),
                        format!("state `{name}` needs exactly one of `joint` or `body`"),
                    ));
                }
            };
            if s.init[0] > s.init[1] {
                return Err(self.err(
                    s.name.span(),
                    format!("field `init` of state `{name}` must be [low, high] with low ≤ high"),
                ));
            }
            if s.process_noise < 0.0 {
                return Err(self.err(
                    s.name.span(),
                    format!("field `process_noise` of state `{name}` must be ≥ 0"),
                ));
            }
            if s.process_noise > 0.0 && !q.is_rate() {
                return Err(self.err(
                    s.name.span(),
                    format!("state `{name}`: process noise acts on rates (velocities) only"),
                ));
            }
            if out.iter().any(|x| &x.name == name) {
                return Err(self.err(s.name.span(), format!("duplicate state name `{name}`")));
            }
            out.push(State {
                name: name.clone(),
                unit: s.unit.clone(),
                source,
                quantity: q,
                gain: s.gain,
                offset: s.offset,
                wrap: s.wrap,
                init: s.init,
                scale: s.scale,
                process_noise: s.process_noise,
            });
        }
        Ok(out)
    }

    /// `[[observation]]`: at least one; each reads a declared state; noise ≥ 0.
    pub(super) fn observations(
        &self,
        f: &PlantFile,
        states: &[State],
    ) -> Result<Vec<Observation>, SpecError> {
        if f.observation.get_ref().is_empty() {
            return Err(self.err(
                f.observation.span(),
                "the observation is empty: declare at least one `[[observation]]`",
            ));
        }
        let mut out = Vec::new();
        for o in f.observation.get_ref() {
            let Some(j) = states.iter().position(|s| &s.name == o.state.get_ref()) else {
                let names: Vec<&str> = states.iter().map(|s| s.name.as_str()).collect();
                return Err(self.err(
                    o.state.span(),
                    format!(
                        "observation `{}` refers to state `{}`, which is not declared (states: {})",
                        o.name,
                        o.state.get_ref(),
                        names.join(", ")
                    ),
                ));
            };
            if o.noise < 0.0 {
                return Err(self.err(
                    o.state.span(),
                    format!("field `noise` of observation `{}` must be ≥ 0", o.name),
                ));
            }
            let scale = o.scale.unwrap_or(match o.func {
                ObsFn::Cos | ObsFn::Sin => 1.0,
                ObsFn::Identity => states[j].scale.unwrap_or(1.0),
            });
            let bounds = match &o.bounds {
                Some(b) => {
                    let [lo, hi] = *b.get_ref();
                    if lo >= hi {
                        return Err(self.err(
                            b.span(),
                            format!(
                                "field `bounds` of observation `{}` must be [low, high] with low < high, got [{lo}, {hi}]",
                                o.name
                            ),
                        ));
                    }
                    [lo, hi]
                }
                None => match o.func {
                    ObsFn::Cos | ObsFn::Sin => [-1.0, 1.0],
                    ObsFn::Identity => [f64::NEG_INFINITY, f64::INFINITY],
                },
            };
            out.push(Observation {
                name: o.name.clone(),
                state: j,
                func: o.func,
                noise: o.noise,
                scale,
                bounds,
            });
        }
        Ok(out)
    }

    /// `[[termination]]`: each tests exactly one declared state, or one world
    /// axis of a point on a declared body; bounds combined into `[low, high]`.
    /// `[[termination]]` (`constraints = false`) or `[[constraint]]` entries.
    pub(super) fn terminations(
        &self,
        list: &[TerminationSpec],
        constraints: bool,
        bodies: &[Body],
        states: &[State],
        actuators: &[Actuator],
    ) -> Result<Vec<Termination>, SpecError> {
        let what = if constraints {
            "constraint"
        } else {
            "termination"
        };
        let body_names: Vec<String> = bodies.iter().map(|b| b.name.clone()).collect();
        let mut out = Vec::new();
        for t in list {
            let signal = match (&t.state, &t.body, &t.actuator_rate) {
                (None, None, Some(a)) if constraints => {
                    let Some(i) = actuators.iter().position(|x| &x.name == a.get_ref()) else {
                        let names: Vec<&str> = actuators.iter().map(|x| x.name.as_str()).collect();
                        return Err(self.err(
                            a.span(),
                            format!(
                                "constraint refers to actuator `{}`, which is not declared (actuators: {})",
                                a.get_ref(),
                                names.join(", ")
                            ),
                        ));
                    };
                    Signal::ActuatorRate(i)
                }
                (_, _, Some(a)) if !constraints => {
                    return Err(self.err(
                        a.span(),
                        "`actuator_rate` belongs to a `[[constraint]]`; a termination tests a state or a body point",
                    ));
                }
                (Some(s), None, None) => {
                    let Some(i) = states.iter().position(|x| &x.name == s.get_ref()) else {
                        return Err(self.err(
                            s.span(),
                            format!(
                                "{what} refers to state `{}`, which is not declared",
                                s.get_ref()
                            ),
                        ));
                    };
                    Signal::State(i)
                }
                (None, Some(b), None) => {
                    let body = self.body_index(&body_names, b)?;
                    let axis = match t.axis.as_deref() {
                        Some("x") => 0,
                        Some("y") => 1,
                        _ => {
                            return Err(self.err(
                                b.span(),
                                format!("a body {what} needs `axis = \"x\"` or `\"y\"`"),
                            ));
                        }
                    };
                    Signal::BodyPoint {
                        body,
                        point: t.point,
                        axis,
                    }
                }
                _ => {
                    return Err(self.at_line(
                        1,
                        format!(
                            "{what} `{}` needs exactly one of {}",
                            t.name,
                            if constraints {
                                "`state`, `body` or `actuator_rate`"
                            } else {
                                "`state` or `body`"
                            }
                        ),
                    ));
                }
            };
            if t.min.is_none() && t.max.is_none() && t.abs_max.is_none() {
                let span = t
                    .state
                    .as_ref()
                    .or(t.body.as_ref())
                    .or(t.actuator_rate.as_ref())
                    .map(|s| s.span());
                let line = span.map_or(1, |s| crate::plant::spec::line_of(self.text, s.start));
                return Err(self.at_line(
                    line,
                    format!(
                        "{what} `{}` has no bound: give `min`, `max` or `abs_max` (without one it never fires)",
                        t.name
                    ),
                ));
            }
            let (mut low, mut high) = (
                t.min.unwrap_or(f64::NEG_INFINITY),
                t.max.unwrap_or(f64::INFINITY),
            );
            if let Some(a) = t.abs_max {
                low = low.max(-a);
                high = high.min(a);
            }
            out.push(Termination {
                name: t.name.clone(),
                signal,
                low,
                high,
            });
        }
        Ok(out)
    }
}
