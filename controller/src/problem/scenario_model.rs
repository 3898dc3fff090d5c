//! [`ScenarioModel`]: a model with the scenario's disturbances set before
//! every step and, on the prediction model, the estimated disturbance added
//! after it.

use std::sync::Arc;

use super::{Forecast, Scenario, TimeTable};
use crate::model::{Model, ModelError};

/// A [`Model`] that, before every step at control step j (its clock), sets
/// the disturbances: on the plant the table's values at t_j; on the
/// prediction model the forecast made at the current control step k
/// (`exact`: the table at t_j; `persistence`: the table at t_k; `none`:
/// nothing). With estimation on, the estimated constant disturbance d is
/// added to every step's result: x_{j+1} = f(x_j, u_j) + d (the inner model
/// is put in that state). [`Model::begin_step`] sets k and updates d from
/// the one-step prediction error (docs/algorithm.md §7).
#[derive(Debug)]
pub struct ScenarioModel<M> {
    inner: M,
    table: Option<Arc<TimeTable>>,
    forecast: Forecast,
    t0: f64,
    dt: f64,
    /// The control step of the next step.
    clock: usize,
    /// The current control step k (persistence forecasts are made at it).
    now: usize,
    gain: Option<f64>,
    offset: Vec<f64>,
    /// x_{k-1}, measured at the last `begin_step`.
    last: Option<Vec<f64>>,
}

/// A saved [`ScenarioModel`]: the inner model's snapshot and the clock.
#[derive(Debug)]
pub struct ScenarioSnapshot<S> {
    inner: S,
    clock: usize,
}

impl<M: Model> ScenarioModel<M> {
    fn wrap(
        mut inner: M,
        scenario: &Scenario,
        forecast: Forecast,
        gain: Option<f64>,
    ) -> Result<Self, ModelError> {
        let table = scenario
            .disturbances
            .as_ref()
            .filter(|_| forecast != Forecast::None)
            .map(|d| d.table.clone());
        if let Some(t) = &table {
            inner.bind_disturbances(&t.names)?;
        }
        let n = inner.state_names().len();
        Ok(Self {
            inner,
            table,
            forecast,
            t0: scenario.t0,
            dt: scenario.dt,
            clock: 0,
            now: 0,
            gain,
            offset: vec![0.0; n],
            last: None,
        })
    }

    /// The plant: the disturbances as the table gives them, no estimate.
    pub fn plant(inner: M, scenario: &Scenario) -> Result<Self, ModelError> {
        Self::wrap(inner, scenario, Forecast::Exact, None)
    }

    /// The prediction model: the scenario's forecast and estimator.
    pub fn prediction(inner: M, scenario: &Scenario) -> Result<Self, ModelError> {
        let forecast = scenario
            .disturbances
            .as_ref()
            .map_or(Forecast::None, |d| d.forecast);
        Self::wrap(inner, scenario, forecast, scenario.estimation)
    }

    /// The estimated disturbance d (zeros without estimation).
    pub fn estimate(&self) -> &[f64] {
        &self.offset
    }

    /// The wrapped model.
    pub fn inner_mut(&mut self) -> &mut M {
        &mut self.inner
    }

    fn values(&self) -> Option<Vec<f64>> {
        let table = self.table.as_ref()?;
        let at = match self.forecast {
            Forecast::Exact => self.clock,
            Forecast::Persistence => self.now,
            Forecast::None => return None,
        };
        Some(table.row(self.t0 + at as f64 * self.dt))
    }
}

impl<M: Model> Model for ScenarioModel<M> {
    type Snapshot = ScenarioSnapshot<M::Snapshot>;

    fn state_names(&self) -> Vec<String> {
        self.inner.state_names()
    }
    fn control_names(&self) -> Vec<String> {
        self.inner.control_names()
    }
    fn state(&mut self) -> Result<Vec<f64>, ModelError> {
        self.inner.state()
    }
    fn set_state(&mut self, x: &[f64]) -> Result<(), ModelError> {
        self.inner.set_state(x)
    }
    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, ModelError> {
        if let Some(v) = self.values() {
            self.inner.set_disturbances(&v)?;
        }
        let mut x = self.inner.step(u)?;
        self.clock += 1;
        if self.offset.iter().any(|d| *d != 0.0) {
            x.iter_mut().zip(&self.offset).for_each(|(x, d)| *x += d);
            self.inner.set_state(&x)?;
        }
        Ok(x)
    }
    fn save(&mut self) -> Result<Self::Snapshot, ModelError> {
        Ok(ScenarioSnapshot {
            inner: self.inner.save()?,
            clock: self.clock,
        })
    }
    fn restore(&mut self, snapshot: &Self::Snapshot) -> Result<(), ModelError> {
        self.inner.restore(&snapshot.inner)?;
        self.clock = snapshot.clock;
        Ok(())
    }
    fn control_limits(&self) -> Vec<(f64, f64)> {
        self.inner.control_limits()
    }
    fn state_limits(&self) -> Vec<(f64, f64)> {
        self.inner.state_limits()
    }
    fn bind_disturbances(&mut self, names: &[String]) -> Result<(), ModelError> {
        self.inner.bind_disturbances(names)
    }
    fn set_disturbances(&mut self, values: &[f64]) -> Result<(), ModelError> {
        self.inner.set_disturbances(values)
    }
    fn begin_step(&mut self, k: usize, x: &[f64], u_prev: &[f64]) -> Result<(), ModelError> {
        if let Some(gain) = self.gain {
            if let Some(prev) = self.last.take().filter(|_| k > 0) {
                // x^_k = f(x_{k-1}, u_{k-1}) + d, as predicted at k - 1.
                let saved = self.save()?;
                self.clock = k - 1;
                self.now = k - 1;
                self.inner.set_state(&prev)?;
                let predicted = self.step(u_prev)?;
                self.restore(&saved)?;
                for ((d, x), p) in self.offset.iter_mut().zip(x).zip(&predicted) {
                    *d += gain * (x - p);
                }
            }
            self.last = Some(x.to_vec());
        }
        self.clock = k;
        self.now = k;
        self.inner.begin_step(k, x, u_prev)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::Disturbances;

    /// x' = x + dt (d - x) + u: a first-order lag to the disturbance d.
    struct Lag {
        x: f64,
        d: f64,
        bound: bool,
        plant_bias: f64,
    }

    impl Model for Lag {
        type Snapshot = f64;
        fn state_names(&self) -> Vec<String> {
            vec!["x".into()]
        }
        fn control_names(&self) -> Vec<String> {
            vec!["u".into()]
        }
        fn state(&mut self) -> Result<Vec<f64>, ModelError> {
            Ok(vec![self.x])
        }
        fn set_state(&mut self, x: &[f64]) -> Result<(), ModelError> {
            self.x = x[0];
            Ok(())
        }
        fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, ModelError> {
            self.x += 0.5 * (self.d - self.x) + u[0] + self.plant_bias;
            Ok(vec![self.x])
        }
        fn save(&mut self) -> Result<f64, ModelError> {
            Ok(self.x)
        }
        fn restore(&mut self, s: &f64) -> Result<(), ModelError> {
            self.x = *s;
            Ok(())
        }
        fn bind_disturbances(&mut self, names: &[String]) -> Result<(), ModelError> {
            assert_eq!(names, ["d"]);
            self.bound = true;
            Ok(())
        }
        fn set_disturbances(&mut self, v: &[f64]) -> Result<(), ModelError> {
            assert!(self.bound);
            self.d = v[0];
            Ok(())
        }
    }

    fn scenario(forecast: Forecast) -> Scenario {
        let table = TimeTable::new(
            "d.csv".into(),
            vec!["d".into()],
            vec![0.0, 10.0],
            vec![vec![0.0, 10.0]],
        )
        .unwrap();
        Scenario {
            dt: 1.0,
            disturbances: Some(Disturbances {
                table: Arc::new(table),
                forecast,
            }),
            ..Scenario::default()
        }
    }

    fn lag(bias: f64) -> Lag {
        Lag {
            x: 0.0,
            d: 0.0,
            bound: false,
            plant_bias: bias,
        }
    }

    #[test]
    fn the_plant_gets_the_table_and_the_model_its_forecast() {
        let s = scenario(Forecast::Exact);
        let mut plant = ScenarioModel::plant(lag(0.0), &s).unwrap();
        plant.step(&[0.0]).unwrap();
        plant.step(&[0.0]).unwrap();
        assert_eq!(plant.inner_mut().d, 1.0, "d(t_1) before the second step");
        for (forecast, expect) in [
            (Forecast::Exact, 4.0),
            (Forecast::Persistence, 2.0),
            (Forecast::None, 0.0),
        ] {
            let mut m = ScenarioModel::prediction(lag(0.0), &scenario(forecast)).unwrap();
            m.begin_step(2, &[0.0], &[0.0]).unwrap();
            let saved = m.save().unwrap();
            for _ in 0..3 {
                m.step(&[0.0]).unwrap();
            }
            assert_eq!(m.inner_mut().d, expect, "{forecast:?}");
            m.restore(&saved).unwrap();
            m.step(&[0.0]).unwrap();
            let after = if forecast == Forecast::None { 0.0 } else { 2.0 };
            assert_eq!(m.inner_mut().d, after, "{forecast:?}: the clock restored");
        }
    }

    #[test]
    fn the_estimate_converges_to_the_plants_bias() {
        let mut s = Scenario {
            dt: 1.0,
            ..Scenario::default()
        };
        s.estimation = Some(0.5);
        let mut plant = lag(0.3);
        let mut model = ScenarioModel::prediction(lag(0.0), &s).unwrap();
        let mut u_prev = vec![0.0];
        for k in 0..40 {
            let x = plant.state().unwrap();
            model.begin_step(k, &x, &u_prev).unwrap();
            let u = vec![0.1];
            plant.step(&u).unwrap();
            u_prev = u;
        }
        assert!(
            (model.estimate()[0] - 0.3).abs() < 1e-6,
            "{:?}",
            model.estimate()
        );
        // With the estimate, the model predicts the plant's step.
        let x = plant.state().unwrap();
        model.set_state(&x).unwrap();
        let predicted = model.step(&[0.1]).unwrap();
        let actual = plant.step(&[0.1]).unwrap();
        assert!((predicted[0] - actual[0]).abs() < 1e-6);
    }
}
