//! Value access of an FMI 3.0 instance: by name (scalars and arrays,
//! checked against causality and variability) and by value reference.

use super::*;

impl Instance3 {
    fn variable(&self, name: &str) -> Result<&Variable, Error> {
        self.inner
            .fmu
            .description()
            .variable(name)
            .ok_or_else(|| Error::UnknownVariable(name.to_string()))
    }

    /// Checks that `v` may be set now (the FMI 2.0 rules, which FMI 3.0
    /// keeps for these causalities).
    fn settable(&self, v: &Variable) -> Result<(), Error> {
        let no = |reason: String| {
            Err(Error::NotSettable {
                name: v.name.clone(),
                reason,
            })
        };
        if v.variability == Variability::Constant {
            return no("it is a constant".into());
        }
        let start_given = matches!(v.initial, Some(Initial::Exact | Initial::Approx));
        match v.causality {
            Causality::Input | Causality::Parameter => {}
            Causality::Output | Causality::Local if start_given => {}
            c => return no(format!("its causality is {c}")),
        }
        if self.inner.lock().phase == Phase::Stepping
            && !(v.causality == Causality::Input || v.variability == Variability::Tunable)
        {
            return no(format!(
                "after initialization only inputs and tunable parameters can be set ({} is {} {})",
                v.name, v.variability, v.causality
            ));
        }
        Ok(())
    }

    /// Sets a scalar start value, parameter or input by name (an array
    /// takes [`Instance3::set_values`]).
    pub fn set_value(&mut self, name: &str, value: &Value) -> Result<(), Error> {
        self.set_values(name, std::slice::from_ref(value))
    }

    /// Sets all values of a variable (one for a scalar, every element of an
    /// array, row-major), checking type, count and phase.
    pub fn set_values(&mut self, name: &str, values: &[Value]) -> Result<(), Error> {
        let fmu = self.inner.fmu.clone();
        let v = fmu
            .description()
            .variable(name)
            .ok_or_else(|| Error::UnknownVariable(name.to_string()))?;
        if values.len() != v.size() {
            return Err(Error::BadValue {
                name: name.to_string(),
                message: format!(
                    "{} values for {} (of dimensions {:?})",
                    values.len(),
                    v.size(),
                    v.dimensions
                ),
            });
        }
        for value in values {
            let (requested, ok) = match value {
                Value::Real(_) => ("Float64", v.ty == VarType::Real),
                Value::Integer(_) => ("Int32", v.ty == VarType::Integer),
                Value::Boolean(_) => ("Boolean", v.ty == VarType::Boolean),
                Value::String(_) => ("String", v.ty == VarType::String),
            };
            if !ok {
                return Err(Error::TypeMismatch {
                    name: name.to_string(),
                    actual: fmi3_type_name(v.ty),
                    requested,
                });
            }
        }
        self.settable(v)?;
        let vr = [v.value_reference];
        let n = values.len();
        let fns = self.inner.fns();
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3Set*", false)?;
        let (function, s) = match v.ty {
            VarType::Real => {
                let x: Vec<f64> = values
                    .iter()
                    .map(|v| if let Value::Real(x) = v { *x } else { 0.0 })
                    .collect();
                // SAFETY: live instance; one reference and `n` values.
                (
                    "fmi3SetFloat64",
                    fmi_call!(fns.set_float64; raw.inst, vr.as_ptr(), 1, x.as_ptr(), n),
                )
            }
            VarType::Integer | VarType::Enumeration => {
                let x: Vec<i32> = values
                    .iter()
                    .map(|v| if let Value::Integer(x) = v { *x } else { 0 })
                    .collect();
                // SAFETY: as above.
                (
                    "fmi3SetInt32",
                    fmi_call!(fns.set_int32; raw.inst, vr.as_ptr(), 1, x.as_ptr(), n),
                )
            }
            VarType::Boolean => {
                let x: Vec<bool> = values
                    .iter()
                    .map(|v| matches!(v, Value::Boolean(true)))
                    .collect();
                // SAFETY: as above.
                (
                    "fmi3SetBoolean",
                    fmi_call!(fns.set_boolean; raw.inst, vr.as_ptr(), 1, x.as_ptr(), n),
                )
            }
            VarType::String => {
                let c: Vec<CString> = values
                    .iter()
                    .map(|v| match v {
                        Value::String(s) => CString::new(s.as_str()).map_err(|_| Error::BadValue {
                            name: name.to_string(),
                            message: "the string contains NUL".into(),
                        }),
                        _ => Ok(CString::default()),
                    })
                    .collect::<Result<_, _>>()?;
                let p: Vec<fmi3String> = c.iter().map(|c| c.as_ptr()).collect();
                // SAFETY: as above; the strings outlive the call.
                (
                    "fmi3SetString",
                    fmi_call!(fns.set_string; raw.inst, vr.as_ptr(), 1, p.as_ptr(), n),
                )
            }
        };
        self.check(&mut raw, function, s)
    }

    /// Parses `text` for the type of variable `name` (an array takes its
    /// values separated by spaces or commas, optionally in brackets:
    /// `1 2 3`, `[1, 2, 3]`) and sets it.
    pub fn set_value_str(&mut self, name: &str, text: &str) -> Result<(), Error> {
        let v = self.variable(name)?;
        let ty = v.ty;
        let items: Vec<&str> = if v.dimensions.is_empty() || ty == VarType::String {
            vec![text]
        } else {
            let t = text.trim();
            let t = t
                .strip_prefix('[')
                .and_then(|t| t.strip_suffix(']'))
                .unwrap_or(t);
            t.split(|c: char| c == ',' || c.is_ascii_whitespace())
                .filter(|s| !s.is_empty())
                .collect()
        };
        let values = items
            .iter()
            .map(|t| Value::parse(ty, t))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|message| Error::BadValue {
                name: name.to_string(),
                message,
            })?;
        self.set_values(name, &values)
    }

    /// Reads a scalar by name (the first element of an array: see
    /// [`Instance3::get_values`]).
    pub fn get_value(&mut self, name: &str) -> Result<Value, Error> {
        let mut all = self.get_values(name)?;
        if all.is_empty() {
            return Err(Error::BadValue {
                name: name.to_string(),
                message: "the array has no elements".into(),
            });
        }
        Ok(all.swap_remove(0))
    }

    /// Reads all values of a variable by name, row-major.
    pub fn get_values(&mut self, name: &str) -> Result<Vec<Value>, Error> {
        let v = self.variable(name)?;
        let (ty, vr, n) = (v.ty, [v.value_reference], v.size());
        let fns = self.inner.fns();
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3Get*", true)?;
        match ty {
            VarType::Real => {
                let mut x = vec![0.0; n];
                // SAFETY: live instance; one reference, `n` output slots.
                let s = fmi_call!(fns.get_float64; raw.inst, vr.as_ptr(), 1, x.as_mut_ptr(), n);
                self.check(&mut raw, "fmi3GetFloat64", s)?;
                Ok(x.into_iter().map(Value::Real).collect())
            }
            VarType::Integer | VarType::Enumeration => {
                let mut x = vec![0i32; n];
                // SAFETY: as above.
                let s = fmi_call!(fns.get_int32; raw.inst, vr.as_ptr(), 1, x.as_mut_ptr(), n);
                self.check(&mut raw, "fmi3GetInt32", s)?;
                Ok(x.into_iter().map(Value::Integer).collect())
            }
            VarType::Boolean => {
                let mut x = vec![0u8; n];
                // SAFETY: as above; bytes, read as `!= 0`.
                let s = fmi_call!(fns.get_boolean; raw.inst, vr.as_ptr(), 1, x.as_mut_ptr() as *mut fmi3Boolean, n);
                self.check(&mut raw, "fmi3GetBoolean", s)?;
                Ok(x.into_iter().map(|b| Value::Boolean(b != 0)).collect())
            }
            VarType::String => {
                let mut p: Vec<fmi3String> = vec![std::ptr::null(); n];
                // SAFETY: as above.
                let s = fmi_call!(fns.get_string; raw.inst, vr.as_ptr(), 1, p.as_mut_ptr(), n);
                self.check(&mut raw, "fmi3GetString", s)?;
                Ok(p.into_iter()
                    .map(|p| {
                        Value::String(if p.is_null() {
                            String::new()
                        } else {
                            // SAFETY: a NUL-terminated string valid until the
                            // FMU's next call; copied now.
                            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                        })
                    })
                    .collect())
            }
        }
    }

    /// `fmi3SetFloat64` on whole variables by value reference (inside the
    /// crate: the input table of `simulate`).
    #[allow(dead_code)] // the input table of `simulate`, once it takes FMI 3.0
    pub(crate) fn set_real_vrs(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error> {
        let f = self.inner.fns().set_float64;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetFloat64", false)?;
        // SAFETY: live instance; scalars: one value per reference.
        let s = fmi_call!(f; raw.inst, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len());
        self.check(&mut raw, "fmi3SetFloat64", s)
    }

    /// `fmi3SetInt32` by value reference (inside the crate only).
    #[allow(dead_code)] // the input table of `simulate`, once it takes FMI 3.0
    pub(crate) fn set_integer_vrs(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        let f = self.inner.fns().set_int32;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetInt32", false)?;
        // SAFETY: as above.
        let s = fmi_call!(f; raw.inst, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len());
        self.check(&mut raw, "fmi3SetInt32", s)
    }

    /// `fmi3SetBoolean` by value reference (inside the crate only).
    #[allow(dead_code)] // the input table of `simulate`, once it takes FMI 3.0
    pub(crate) fn set_boolean_vrs(&mut self, vrs: &[u32], values: &[bool]) -> Result<(), Error> {
        let f = self.inner.fns().set_boolean;
        let mut raw = self.inner.lock();
        self.usable(&raw, "fmi3SetBoolean", false)?;
        // SAFETY: as above.
        let s = fmi_call!(f; raw.inst, vrs.as_ptr(), vrs.len(), values.as_ptr(), values.len());
        self.check(&mut raw, "fmi3SetBoolean", s)
    }

    fn check_len<T>(refs: &Refs<T>, given: usize, function: &'static str) -> Result<(), Error> {
        if given != refs.vrs.len() {
            return Err(Error::Length {
                function,
                expected: refs.vrs.len(),
                given,
            });
        }
        Ok(())
    }

    /// One typed get of all the variables of `e` into `buf` (`n_values`).
    fn get_raw<B: Copy>(
        &self,
        f: unsafe extern "C" fn(fmi3Instance, *const u32, usize, *mut B, usize) -> fmi3Status,
        function: &'static str,
        e: &Elements,
        buf: &mut [B],
    ) -> Result<(), Error> {
        debug_assert_eq!(buf.len(), e.n_values);
        let mut raw = self.inner.lock();
        self.usable(&raw, function, true)?;
        // SAFETY: live instance; the references and the buffer of `n_values`.
        let s = fmi_call!(f; raw.inst, e.call_vrs.as_ptr(), e.call_vrs.len(), buf.as_mut_ptr(), buf.len());
        self.check(&mut raw, function, s)
    }

    fn set_raw<B: Copy>(
        &self,
        f: unsafe extern "C" fn(fmi3Instance, *const u32, usize, *const B, usize) -> fmi3Status,
        function: &'static str,
        e: &Elements,
        buf: &[B],
    ) -> Result<(), Error> {
        let mut raw = self.inner.lock();
        self.usable(&raw, function, false)?;
        // SAFETY: live instance; the references and the buffer of `n_values`.
        let s =
            fmi_call!(f; raw.inst, e.call_vrs.as_ptr(), e.call_vrs.len(), buf.as_ptr(), buf.len());
        self.check(&mut raw, function, s)
    }

    /// `fmi3GetFloat64` through pre-resolved handles.
    pub fn get_real(&mut self, refs: &Refs<f64>, out: &mut [f64]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, out.len(), "fmi3GetFloat64")?;
        if e.whole {
            return self.get_raw(self.inner.fns().get_float64, "fmi3GetFloat64", e, out);
        }
        let mut buf = vec![0.0; e.n_values];
        self.get_raw(self.inner.fns().get_float64, "fmi3GetFloat64", e, &mut buf)?;
        for (o, &p) in out.iter_mut().zip(&e.pick) {
            *o = buf[p];
        }
        Ok(())
    }

    /// `fmi3SetFloat64` through pre-resolved handles (array elements not
    /// named keep their values: they are read first).
    pub fn set_real(&mut self, refs: &Refs<f64>, values: &[f64]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, values.len(), "fmi3SetFloat64")?;
        let f = self.inner.fns().set_float64;
        if e.whole {
            return self.set_raw(f, "fmi3SetFloat64", e, values);
        }
        let mut buf = vec![0.0; e.n_values];
        self.get_raw(self.inner.fns().get_float64, "fmi3GetFloat64", e, &mut buf)?;
        for (&v, &p) in values.iter().zip(&e.pick) {
            buf[p] = v;
        }
        self.set_raw(f, "fmi3SetFloat64", e, &buf)
    }

    /// `fmi3GetInt32` through pre-resolved handles.
    pub fn get_integer(&mut self, refs: &Refs<i32>, out: &mut [i32]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, out.len(), "fmi3GetInt32")?;
        let mut buf = vec![0; e.n_values];
        self.get_raw(self.inner.fns().get_int32, "fmi3GetInt32", e, &mut buf)?;
        for (o, &p) in out.iter_mut().zip(&e.pick) {
            *o = buf[p];
        }
        Ok(())
    }

    /// `fmi3SetInt32` through pre-resolved handles.
    pub fn set_integer(&mut self, refs: &Refs<i32>, values: &[i32]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, values.len(), "fmi3SetInt32")?;
        let mut buf = vec![0; e.n_values];
        if !e.whole {
            self.get_raw(self.inner.fns().get_int32, "fmi3GetInt32", e, &mut buf)?;
        }
        for (&v, &p) in values.iter().zip(&e.pick) {
            buf[p] = v;
        }
        self.set_raw(self.inner.fns().set_int32, "fmi3SetInt32", e, &buf)
    }

    /// `fmi3GetBoolean` through pre-resolved handles.
    pub fn get_boolean(&mut self, refs: &Refs<bool>, out: &mut [bool]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, out.len(), "fmi3GetBoolean")?;
        let mut buf = vec![0u8; e.n_values];
        // Read as bytes: a foreign `bool` other than 0 or 1 stays a number.
        let f = self.inner.fns().get_boolean;
        // SAFETY: the same function with `*mut u8` for `*mut bool` (one byte each).
        let g: unsafe extern "C" fn(fmi3Instance, *const u32, usize, *mut u8, usize) -> fmi3Status =
            unsafe { std::mem::transmute(f) };
        self.get_raw(g, "fmi3GetBoolean", e, &mut buf)?;
        for (o, &p) in out.iter_mut().zip(&e.pick) {
            *o = buf[p] != 0;
        }
        Ok(())
    }

    /// `fmi3SetBoolean` through pre-resolved handles.
    pub fn set_boolean(&mut self, refs: &Refs<bool>, values: &[bool]) -> Result<(), Error> {
        let e = self.own(refs)?;
        Self::check_len(refs, values.len(), "fmi3SetBoolean")?;
        let mut buf = vec![false; e.n_values];
        if !e.whole {
            let mut bytes = vec![0u8; e.n_values];
            let f = self.inner.fns().get_boolean;
            // SAFETY: as in get_boolean.
            let g: unsafe extern "C" fn(
                fmi3Instance,
                *const u32,
                usize,
                *mut u8,
                usize,
            ) -> fmi3Status = unsafe { std::mem::transmute(f) };
            self.get_raw(g, "fmi3GetBoolean", e, &mut bytes)?;
            for (b, x) in buf.iter_mut().zip(bytes) {
                *b = x != 0;
            }
        }
        for (&v, &p) in values.iter().zip(&e.pick) {
            buf[p] = v;
        }
        self.set_raw(self.inner.fns().set_boolean, "fmi3SetBoolean", e, &buf)
    }
}

/// The FMI 3.0 element name of a type (`Float64`, `Int32`, ...).
pub fn fmi3_type_name(ty: VarType) -> &'static str {
    match ty {
        VarType::Real => "Float64",
        VarType::Integer => "Int32",
        VarType::Boolean => "Boolean",
        VarType::String => "String",
        VarType::Enumeration => "Enumeration",
    }
}
