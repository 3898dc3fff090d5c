//! [`Experiment::validate`]: every value that can be checked without the plant.

use super::*;

impl Experiment {
    /// Checks every value that can be checked without the plant.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
    pub fn validate(&self) -> Result<(), ConfigError> {
        // An empty id is filled in by the caller (the FMU's file name).
        if !self.id.is_empty() && !is_plain_name(&self.id) {
            return Err(invalid(
                "id",
                format!(
                    "`{}` is not a plain name (1 to 64 letters, digits, `_`, `-`, `.`, not \
                     starting with `.`): it names the folder results/<id>/",
                    self.id.escape_debug()
                ),
            ));
        }
        if self.seeds == 0 {
            return Err(invalid("seeds", "must be at least 1"));
        }
        if self.steps == Some(0) {
            return Err(invalid("steps", "must be at least 1"));
        }
        if let Some(h) = self.step_size
            && !(h > 0.0 && h.is_finite())
        {
            return Err(invalid("step_size", "must be a finite number > 0"));
        }
        for (name, b) in &self.bounds {
            if !(b.min < b.max) || !b.min.is_finite() || !b.max.is_finite() {
                return Err(invalid(
                    format!("bounds.{name}"),
                    format!("min {} must be below max {} (both finite)", b.min, b.max),
                ));
            }
        }
        for (name, b) in &self.cost.comfort {
            if !(b.min < b.max) || !b.min.is_finite() || !b.max.is_finite() {
                return Err(invalid(
                    format!("cost.comfort.{name}"),
                    format!("min {} must be below max {} (both finite)", b.min, b.max),
                ));
            }
        }
        for (field, map) in [
            ("cost.target", &self.cost.target),
            ("initial", &self.initial),
        ] {
            if let Some((k, v)) = map.iter().find(|(_, v)| !v.is_finite()) {
                return Err(invalid(
                    format!("{field}.{k}"),
                    format!("{v} is not a finite number"),
                ));
            }
            if let Some((k, v)) = map.iter().find(|(_, v)| v.abs() > MAX_COST_MAGNITUDE) {
                return Err(invalid(
                    format!("{field}.{k}"),
                    format!("{v} is beyond +-{MAX_COST_MAGNITUDE:e}"),
                ));
            }
        }
        for (k, v) in &self.parameters {
            if let ParamValue::Number(x) = v
                && !x.is_finite()
            {
                return Err(invalid(
                    format!("parameters.{k}"),
                    format!("{x} is not a finite number"),
                ));
            }
        }
        validate_policy(&self.policy, "policy")?;
        if let Some(p) = &self.online.policy {
            validate_policy(p, "online.policy")?;
        }
        let c = &self.cost;
        for (field, map) in [
            ("cost.state_weights", &c.state_weights),
            ("cost.control_weights", &c.control_weights),
            ("cost.rate_weights", &c.rate_weights),
        ] {
            if let Some((k, v)) = map
                .iter()
                .find(|(_, v)| !(**v >= 0.0 && **v <= MAX_COST_MAGNITUDE))
            {
                return Err(invalid(
                    format!("{field}.{k}"),
                    format!("{v} must be a number in [0, {MAX_COST_MAGNITUDE:e}]"),
                ));
            }
        }
        if !(c.lambda_theta >= 0.0 && c.lambda_theta.is_finite()) {
            return Err(invalid("cost.lambda_theta", "must be a finite number >= 0"));
        }
        for (field, o) in [
            ("optimizer", Some(&self.optimizer)),
            ("online.optimizer", self.online.optimizer.as_ref()),
        ] {
            let Some(o) = o else { continue };
            if o.lr() > MAX_LR {
                return Err(invalid(
                    format!("{field}.schedule.lr"),
                    format!("{} is above {MAX_LR}", o.lr()),
                ));
            }
            if let crate::optim::Schedule::Exponential { floor, .. }
            | crate::optim::Schedule::Power { floor, .. } = o.schedule
                && !floor.is_finite()
            {
                return Err(invalid(
                    format!("{field}.schedule.floor"),
                    format!("{floor} is not a finite number"),
                ));
            }
            if let crate::optim::Schedule::Power { power, .. } = o.schedule
                && !power.is_finite()
            {
                return Err(invalid(
                    format!("{field}.schedule.power"),
                    format!("{power} is not a finite number"),
                ));
            }
        }
        for (key, v) in [
            ("limits.memory_mib", self.limits.memory_mib),
            ("limits.work", self.limits.work),
        ] {
            if !(v > 0.0) {
                return Err(invalid(key, format!("{v} must be a number > 0")));
            }
        }
        self.optimizer
            .validate()
            .map_err(|e| invalid(format!("optimizer.{}", e.field), e.reason))?;
        if let Some(o) = &self.online.optimizer {
            o.validate()
                .map_err(|e| invalid(format!("online.optimizer.{}", e.field), e.reason))?;
        }
        if self.online.episodes == 0 {
            return Err(invalid("online.episodes", "must be at least 1"));
        }
        if !(self.online.tolerance >= 0.0 && self.online.tolerance.is_finite()) {
            return Err(invalid("online.tolerance", "must be a finite number >= 0"));
        }
        if self.receding.horizon == 0 {
            return Err(invalid("receding.horizon", "must be at least 1"));
        }
        if self.receding.control_horizon == Some(0) {
            return Err(invalid("receding.control_horizon", "must be at least 1"));
        }
        if !(self.receding.terminal_weight >= 0.0 && self.receding.terminal_weight.is_finite()) {
            return Err(invalid(
                "receding.terminal_weight",
                "must be a finite number >= 0",
            ));
        }
        if !(self.sensitivity.rel_step > 0.0 && self.sensitivity.rel_step < 1.0) {
            return Err(invalid("sensitivity.rel_step", "must be in (0, 1)"));
        }
        for (k, v) in &self.model_parameters {
            if let ParamValue::Number(x) = v
                && !x.is_finite()
            {
                return Err(invalid(
                    format!("model_parameters.{k}"),
                    format!("{x} is not a finite number"),
                ));
            }
        }
        crate::problem::validate(self)
    }
}

#[allow(clippy::neg_cmp_op_on_partial_ord)] // rejects NaN too
fn validate_policy(p: &PolicySettings, prefix: &str) -> Result<(), ConfigError> {
    if p.qubits == 0 {
        return Err(invalid(format!("{prefix}.qubits"), "must be at least 1"));
    }
    if p.layers == 0 {
        return Err(invalid(format!("{prefix}.layers"), "must be at least 1"));
    }
    if p.design == Design::Blocks && p.block == 0 {
        return Err(invalid(format!("{prefix}.block"), "must be at least 1"));
    }
    if p.design == Design::QubitPerState && !p.encoded.is_empty() && p.encoded.len() > p.qubits {
        return Err(invalid(
            format!("{prefix}.encoded"),
            format!(
                "{} encoded states need at least as many qubits ({prefix}.qubits = {})",
                p.encoded.len(),
                p.qubits
            ),
        ));
    }
    if !p.offset.is_empty() && !p.encoded.is_empty() && p.offset.len() != p.encoded.len() {
        return Err(invalid(
            format!("{prefix}.offset"),
            "needs one value per encoded state",
        ));
    }
    if !p.scale.is_empty() && !p.encoded.is_empty() && p.scale.len() != p.encoded.len() {
        return Err(invalid(
            format!("{prefix}.scale"),
            "needs one value per encoded state",
        ));
    }
    if let Some(v) = p.offset.iter().find(|v| !v.is_finite()) {
        return Err(invalid(
            format!("{prefix}.offset"),
            format!("{v} is not a finite number"),
        ));
    }
    if p.scale.iter().any(|s| *s == 0.0 || !s.is_finite()) {
        return Err(invalid(
            format!("{prefix}.scale"),
            "every scale must be finite and non-zero",
        ));
    }
    if let Some(reason) = p.gradient.refuses_shots(p.shots) {
        return Err(invalid(format!("{prefix}.gradient"), reason));
    }
    if let Err(crate::circuit::CircuitError::Invalid { field, reason }) = p.spsa.validate() {
        return Err(invalid(format!("{prefix}.{field}"), reason));
    }
    if let Init::Uniform { low, high } = p.init
        && !(low <= high && low.is_finite() && high.is_finite())
    {
        return Err(invalid(
            format!("{prefix}.init"),
            "low must not exceed high (both finite)",
        ));
    }
    if let Init::Ramp { step } = p.init
        && !step.is_finite()
    {
        return Err(invalid(format!("{prefix}.init.step"), "must be finite"));
    }
    Ok(())
}
