//! The control problem beyond a constant target (docs/algorithm.md §7):
//! time-varying references, measured disturbances with their forecast,
//! state constraints and offset-free estimation, for every loop.
//!
//! - [`table`]: time tables (CSV or inline), linear interpolation, held
//!   after the last row.
//! - [`config`]: the TOML sections `[reference]`, `[disturbance]`,
//!   `[constraints]`, `[estimation]`.
//! - [`Scenario`]: those sections resolved against a plant (by index), with
//!   the stage cost's target at each step and the constraint penalties.
//! - [`ScenarioModel`]: a [`crate::model::Model`] wrapper that sets the
//!   disturbances before every step (exact on the plant, the forecast on
//!   the prediction model) and adds the estimated disturbance.

pub mod config;
mod scenario_model;
pub mod table;

use std::borrow::Cow;
use std::sync::Arc;

pub use config::{
    ConstraintSettings, DisturbanceSettings, EstimationSettings, Forecast, StateBound,
    TableSettings,
};
pub use scenario_model::ScenarioModel;
pub use table::TimeTable;

use crate::cost::QuadraticCost;
use crate::experiment::{ConfigError, Experiment};

/// What is wrong with a problem's table or section.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// A table (file or inline) that cannot be used; `origin` names it.
    #[error("{origin}: {reason}")]
    Table {
        /// The file, or the TOML key.
        origin: String,
        /// Why.
        reason: String,
    },
}

/// A time-varying reference: some states' targets over time.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// The table (its columns are states).
    pub table: TimeTable,
    /// The state index of each column.
    pub states: Vec<usize>,
}

/// State bounds with the exact L1 penalty rho * slack.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Constraints {
    /// (state index, min, max); an open end is infinite.
    pub bounds: Vec<(usize, f64, f64)>,
    /// rho: the penalty per unit of violation per stage.
    pub weight: f64,
    /// epsilon: the smoothing width of `receding`'s hinge.
    pub smoothing: f64,
}

impl Constraints {
    /// Whether there is any bound.
    pub fn is_empty(&self) -> bool {
        self.bounds.is_empty()
    }

    /// The violation of each bound at `x`: max(0, min - x_i, x_i - max).
    pub fn violations(&self, x: &[f64]) -> Vec<f64> {
        self.bounds
            .iter()
            .map(|&(i, lo, hi)| (lo - x[i]).max(x[i] - hi).max(0.0))
            .collect()
    }

    /// The exact penalty rho * sum of the violations (the slack of
    /// `classical`'s QP at its optimum).
    pub fn exact_penalty(&self, x: &[f64]) -> f64 {
        self.weight * self.violations(x).iter().sum::<f64>()
    }

    /// `receding`'s smooth penalty rho * sum h(v) over both ends of every
    /// bound, h the Huber-smoothed hinge: 0 for v <= 0, v^2 / (2 eps) up to
    /// eps, v - eps / 2 beyond (the L1 slack penalty, rounded off within
    /// eps of the bound), and its gradient in x.
    pub fn smooth_penalty(&self, x: &[f64]) -> (f64, Vec<f64>) {
        let eps = self.smoothing;
        let hinge = |v: f64| -> (f64, f64) {
            if v <= 0.0 {
                (0.0, 0.0)
            } else if v < eps {
                (v * v / (2.0 * eps), v / eps)
            } else {
                (v - eps / 2.0, 1.0)
            }
        };
        let mut p = 0.0;
        let mut g = vec![0.0; x.len()];
        for &(i, lo, hi) in &self.bounds {
            let (a, da) = hinge(lo - x[i]);
            let (b, db) = hinge(x[i] - hi);
            p += self.weight * (a + b);
            g[i] += self.weight * (db - da);
        }
        (p, g)
    }
}

/// Measured disturbances: the table (plant) and the model's forecast.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbances {
    /// The values over time; the columns name FMU inputs or tunable
    /// parameters.
    pub table: Arc<TimeTable>,
    /// What the prediction model is told.
    pub forecast: Forecast,
}

/// The control problem of a run resolved against the plant: everything
/// the loops need beyond the constant stage cost.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scenario {
    /// Start time (s).
    pub t0: f64,
    /// Communication step (s).
    pub dt: f64,
    /// The time-varying reference, if any.
    pub reference: Option<Reference>,
    /// The state constraints (empty: none).
    pub constraints: Constraints,
    /// The measured disturbances, if any.
    pub disturbances: Option<Disturbances>,
    /// The estimator's gain, when offset-free estimation is on.
    pub estimation: Option<f64>,
}

impl Scenario {
    /// The time of control step `k`.
    pub fn time(&self, k: usize) -> f64 {
        self.t0 + k as f64 * self.dt
    }

    /// The target at step `k` (the reference at t_k over `base`).
    pub fn target_at<'a>(&self, base: &'a [f64], k: usize) -> Cow<'a, [f64]> {
        match &self.reference {
            None => Cow::Borrowed(base),
            Some(r) => {
                let mut t = base.to_vec();
                let time = self.time(k);
                for (j, &i) in r.states.iter().enumerate() {
                    t[i] = r.table.value(j, time);
                }
                Cow::Owned(t)
            }
        }
    }

    /// `cost` with the target of step `k`: the stage cost of the step
    /// that ends at t_k.
    pub fn cost_at<'a>(&self, cost: &'a QuadraticCost, k: usize) -> Cow<'a, QuadraticCost> {
        match &self.reference {
            None => Cow::Borrowed(cost),
            Some(_) => {
                let mut c = cost.clone();
                c.target = self.target_at(&cost.target, k).into_owned();
                Cow::Owned(c)
            }
        }
    }

    /// The disturbance names (empty without disturbances).
    pub fn disturbance_names(&self) -> Vec<String> {
        self.disturbances
            .as_ref()
            .map(|d| d.table.names.clone())
            .unwrap_or_default()
    }

    /// Resolves the problem sections of `e` against the plant's `states`
    /// and `controls`, reading the tables. Errors name the key or file.
    pub fn resolve(
        e: &Experiment,
        states: &[String],
        controls: &[String],
        t0: f64,
        dt: f64,
    ) -> Result<Scenario, ConfigError> {
        let invalid = |field: String, reason: String| ConfigError::Invalid { field, reason };
        let table_err = |field: &str| {
            let field = field.to_string();
            move |e: ProblemError| ConfigError::Invalid {
                field: field.clone(),
                reason: e.to_string(),
            }
        };
        let state = |field: &str, name: &str| {
            states
                .iter()
                .position(|s| s == name)
                .ok_or_else(|| ConfigError::UnknownName {
                    field: field.into(),
                    kind: "state",
                    name: name.into(),
                    available: states.join(", "),
                })
        };
        let reference =
            match read_table(&e.reference, "reference").map_err(table_err("reference"))? {
                None => None,
                Some(table) => {
                    let states = table
                        .names
                        .iter()
                        .map(|n| state("reference", n))
                        .collect::<Result<_, _>>()?;
                    Some(Reference { table, states })
                }
            };
        let disturbances = match read_table(&e.disturbance.table(), "disturbance")
            .map_err(table_err("disturbance"))?
        {
            None => None,
            Some(table) => {
                if let Some(n) = table
                    .names
                    .iter()
                    .find(|n| controls.contains(n) || states.contains(n))
                {
                    return Err(invalid(
                        "disturbance".into(),
                        format!(
                            "{}: column \"{n}\" is a {} of the run, not a disturbance",
                            table.origin,
                            if controls.contains(n) {
                                "control"
                            } else {
                                "state"
                            }
                        ),
                    ));
                }
                Some(Disturbances {
                    table: Arc::new(table),
                    forecast: e.disturbance.forecast,
                })
            }
        };
        let c = &e.constraints;
        let mut bounds = Vec::new();
        for (name, b) in &c.bounds {
            let i = state("constraints.bounds", name)?;
            let (lo, hi) = (
                b.min.unwrap_or(f64::NEG_INFINITY),
                b.max.unwrap_or(f64::INFINITY),
            );
            bounds.push((i, lo, hi));
        }
        Ok(Scenario {
            t0,
            dt,
            reference,
            constraints: Constraints {
                bounds,
                weight: c.weight,
                smoothing: c.smoothing,
            },
            disturbances,
            estimation: e.estimation.enabled.then_some(e.estimation.gain),
        })
    }
}

/// Checks the problem sections that need no plant; errors name the key.
#[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
pub fn validate(e: &Experiment) -> Result<(), ConfigError> {
    let invalid = |field: String, reason: String| Err(ConfigError::Invalid { field, reason });
    let c = &e.constraints;
    for (name, b) in &c.bounds {
        let (lo, hi) = (
            b.min.unwrap_or(f64::NEG_INFINITY),
            b.max.unwrap_or(f64::INFINITY),
        );
        if b.min.is_none() && b.max.is_none() {
            return invalid(
                format!("constraints.bounds.{name}"),
                "give min, max or both".into(),
            );
        }
        if lo.is_nan()
            || hi.is_nan()
            || b.min == Some(f64::INFINITY)
            || b.max == Some(f64::NEG_INFINITY)
            || !(lo <= hi)
        {
            return invalid(
                format!("constraints.bounds.{name}"),
                format!("min {lo} must not exceed max {hi} (both finite when given)"),
            );
        }
    }
    if !(c.weight > 0.0 && c.weight <= crate::experiment::MAX_COST_MAGNITUDE) {
        return invalid(
            "constraints.weight".into(),
            format!("{} must be a number in (0, 1e12]", c.weight),
        );
    }
    if !(c.smoothing > 0.0 && c.smoothing.is_finite()) {
        return invalid(
            "constraints.smoothing".into(),
            format!("{} must be a finite number > 0", c.smoothing),
        );
    }
    let g = e.estimation.gain;
    if !(g > 0.0 && g <= 1.0) {
        return invalid("estimation.gain".into(), format!("{g} must lie in (0, 1]"));
    }
    for (field, t) in [
        ("reference", e.reference.clone()),
        ("disturbance", e.disturbance.table()),
    ] {
        if t.file.is_some() && (!t.time.is_empty() || !t.values.is_empty()) {
            return invalid(
                field.into(),
                "give either file or time and values, not both".into(),
            );
        }
    }
    Ok(())
}

/// Whether the FMU variable `name` can carry a disturbance: a Real input
/// that is not one of `controls`, or a Real tunable parameter. The error
/// says what it is instead.
pub fn check_disturbance(
    md: &fmu::desc::ModelDescription,
    controls: &[String],
    name: &str,
) -> Result<(), String> {
    use fmu::desc::{Causality, VarType, Variability};
    let Some(v) = md.variable(name) else {
        return Err(format!(
            "disturbance \"{name}\": {} has no variable of that name",
            md.model_name
        ));
    };
    let ok = v.ty == VarType::Real
        && ((v.causality == Causality::Input && !controls.iter().any(|c| c == name))
            || (v.causality == Causality::Parameter && v.variability == Variability::Tunable));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "disturbance \"{name}\" is a {} {} {} of {}: a disturbance must be a Real input \
             that is not a control, or a Real tunable parameter (FMI 2.0 sets nothing else \
             while stepping)",
            v.variability,
            v.causality,
            v.ty.name(),
            md.model_name
        ))
    }
}

/// The table of a section: read from its file, or built from its inline
/// rows; `None` when the section gives none.
pub fn read_table(t: &TableSettings, field: &str) -> Result<Option<TimeTable>, ProblemError> {
    if !t.is_given() {
        return Ok(None);
    }
    match &t.file {
        Some(path) => TimeTable::read_csv(path).map(Some),
        None => TimeTable::inline(field, &t.time, &t.values).map(Some),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smooth_penalty_is_the_l1_slack_beyond_epsilon() {
        let c = Constraints {
            bounds: vec![(0, 20.0, 24.0)],
            weight: 10.0,
            smoothing: 0.1,
        };
        assert_eq!(c.smooth_penalty(&[22.0]).0, 0.0);
        let (p, g) = c.smooth_penalty(&[25.0]);
        assert!((p - 10.0 * (1.0 - 0.05)).abs() < 1e-12 && g == vec![10.0]);
        let (p, g) = c.smooth_penalty(&[19.95]);
        assert!((p - 10.0 * 0.05f64.powi(2) / 0.2).abs() < 1e-12, "{p}");
        assert!((g[0] + 10.0 * 0.5).abs() < 1e-9, "{g:?}");
        assert_eq!(c.exact_penalty(&[25.0]), 10.0);
        assert_eq!(c.violations(&[19.0]), vec![1.0]);
        // The gradient is the derivative of the penalty.
        for x in [19.93, 19.99, 24.03, 24.5] {
            let h = 1e-7;
            let fd = (c.smooth_penalty(&[x + h]).0 - c.smooth_penalty(&[x - h]).0) / (2.0 * h);
            assert!((fd - c.smooth_penalty(&[x]).1[0]).abs() < 1e-5, "{x}");
        }
    }

    #[test]
    fn the_reference_replaces_the_target_of_its_states() {
        let table = TimeTable::new(
            "r".into(),
            vec!["b".into()],
            vec![0.0, 1.0, 1.0],
            vec![vec![1.0, 1.0, 2.0]],
        )
        .unwrap();
        let s = Scenario {
            dt: 0.5,
            reference: Some(Reference {
                table,
                states: vec![1],
            }),
            ..Scenario::default()
        };
        assert_eq!(&*s.target_at(&[7.0, 0.0], 1), &[7.0, 1.0]);
        assert_eq!(&*s.target_at(&[7.0, 0.0], 2), &[7.0, 2.0]);
        assert!(matches!(
            Scenario::default().target_at(&[1.0], 3),
            Cow::Borrowed(_)
        ));
    }
}
