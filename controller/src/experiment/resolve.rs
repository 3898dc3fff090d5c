//! [`Experiment::resolve`]: names checked against the plant, everything
//! resolved to indices.

use super::*;

impl Experiment {
    /// Checks names against the plant's `states` and `controls` (with their
    /// declared bounds, `None` when the plant gives none) and resolves
    /// everything to indices.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
    pub fn resolve(
        &self,
        states: &[String],
        controls: &[String],
        declared: &[(Option<f64>, Option<f64>)],
    ) -> Result<Resolved, ConfigError> {
        self.validate()?;
        let find = |field: &str, kind: &'static str, name: &str, list: &[String]| {
            list.iter()
                .position(|s| s == name)
                .ok_or_else(|| ConfigError::UnknownName {
                    field: field.to_string(),
                    kind,
                    name: name.to_string(),
                    available: list.join(", "),
                })
        };
        let state = |field: &str, name: &str| find(field, "state", name, states);
        let control = |field: &str, name: &str| find(field, "control", name, controls);

        let (n, m) = (states.len(), controls.len());
        let mut target = vec![0.0; n];
        let mut q = vec![0.0; n];
        if self.cost.target.is_empty() && !self.reference.is_given() && self.mode != Mode::Classical
        {
            return Err(invalid(
                "cost.target",
                format!(
                    "no target given (give one per state to control; the plant's states: {})",
                    states.join(", ")
                ),
            ));
        }
        for (name, v) in &self.cost.target {
            let i = state("cost.target", name)?;
            target[i] = *v;
            q[i] = 1.0;
        }
        for (name, v) in &self.cost.state_weights {
            q[state("cost.state_weights", name)?] = *v;
        }
        let mut r = vec![0.0; m];
        for (name, v) in &self.cost.control_weights {
            r[control("cost.control_weights", name)?] = *v;
        }
        let mut rd = vec![0.0; m];
        for (name, v) in &self.cost.rate_weights {
            rd[control("cost.rate_weights", name)?] = *v;
        }
        let mut u_min = Vec::with_capacity(m);
        let mut u_max = Vec::with_capacity(m);
        for (j, name) in controls.iter().enumerate() {
            let (lo, hi) = match self.bounds.get(name) {
                Some(b) => (Some(b.min), Some(b.max)),
                None => declared.get(j).copied().unwrap_or((None, None)),
            };
            let (Some(lo), Some(hi)) = (lo.filter(|v| v.is_finite()), hi.filter(|v| v.is_finite()))
            else {
                return Err(invalid(
                    format!("bounds.{name}"),
                    "the plant declares no finite min/max for this control: give --bounds \
                     <name>=MIN:MAX or bounds.<name> = { min = .., max = .. }",
                ));
            };
            if !(lo < hi) {
                return Err(invalid(
                    format!("bounds.{name}"),
                    format!("min {lo} must be below max {hi}"),
                ));
            }
            u_min.push(lo);
            u_max.push(hi);
        }
        for name in self.bounds.keys() {
            control("bounds", name)?;
        }
        let u_scale = u_min
            .iter()
            .zip(&u_max)
            .map(|(a, b): (&f64, &f64)| a.abs().max(b.abs()))
            .collect();
        let p = self.mode_policy();
        let encoded: Vec<usize> = if p.encoded.is_empty() {
            (0..n).collect()
        } else {
            p.encoded
                .iter()
                .map(|s| state("policy.encoded", s))
                .collect::<Result<_, _>>()?
        };
        if p.design == Design::QubitPerState && encoded.len() > p.qubits {
            return Err(invalid(
                "policy.qubits",
                format!("{} qubits cannot encode {} states", p.qubits, encoded.len()),
            ));
        }
        if p.design == Design::QubitPerState && m > p.qubits {
            return Err(invalid(
                "policy.qubits",
                format!("{} qubits cannot read out {} controls", p.qubits, m),
            ));
        }
        let fill = |v: &[f64], field: &str, d: f64| -> Result<Vec<f64>, ConfigError> {
            if v.is_empty() {
                Ok(vec![d; encoded.len()])
            } else if v.len() == encoded.len() {
                Ok(v.to_vec())
            } else {
                Err(invalid(
                    field,
                    format!("needs {} values, one per encoded state", encoded.len()),
                ))
            }
        };
        let offset = fill(&p.offset, "policy.offset", 0.0)?;
        let scale = fill(&p.scale, "policy.scale", 1.0)?;
        let comfort = self
            .cost
            .comfort
            .iter()
            .map(|(name, b)| Ok((state("cost.comfort", name)?, *b)))
            .collect::<Result<_, ConfigError>>()?;
        let initial = self
            .initial
            .iter()
            .map(|(name, v)| Ok((state("initial", name)?, *v)))
            .collect::<Result<_, ConfigError>>()?;
        Ok(Resolved {
            cost: QuadraticCost {
                target,
                q,
                r,
                rd,
                u_scale,
            },
            encoded,
            offset,
            scale,
            u_min,
            u_max,
            comfort,
            initial,
        })
    }
}
