//! An fmpy-compatible Model Exchange run: `fmpy.simulate_fmu` for FMI 2.0
//! Model Exchange (`simulateME` of fmpy 0.3), loop for loop.
//!
//! - communication points t_k = start + k * interval, shortened to input
//!   events, the FMU's time events and the stop time;
//! - one [`MeDriver::advance`] per point (for `euler` one Euler step, as
//!   fmpy's `ForwardEuler`; for the error-controlled solvers up to the point
//!   or the first located state event);
//! - events (input, time, state, step) recorded twice, before and after the
//!   event iteration (fmpy's `record_events=True`), and every return of the
//!   integrator recorded, so a state event adds rows between output points.

use super::simulate::Plan;
use super::{CoSimulation, Error, MeDriver, ModelExchange, SimulateOptions, SimulationResult};
use crate::host::me_driver::{ChatterGuard, isclose};

/// Simulates a Model Exchange instance driven by `driver` (instantiated, not
/// initialized) as `fmpy.simulate_fmu` does for Model Exchange.
pub fn simulate_me<M: ModelExchange>(
    driver: &mut MeDriver<M>,
    options: &SimulateOptions,
) -> Result<SimulationResult, Error> {
    let Plan {
        start,
        stop,
        interval,
        tolerance: _,
        inputs,
        mut warnings,
        mut recorder,
    } = Plan::new(&*driver, options, true)?;
    let mut time = start;
    driver.setup_experiment(None, start, Some(stop))?;
    for (name, text) in &options.start_values {
        driver.set_value_str(name, text)?;
    }
    driver.enter_initialization_mode()?;
    if let Some(inp) = &inputs {
        inp.apply(driver, time, false)?;
    }
    // The initial event iteration and continuous-time mode.
    driver.exit_initialization_mode()?;

    let mut n_steps: u64 = 0;
    let mut events: u32 = 0;
    let mut chatter = ChatterGuard::new(interval);
    loop {
        recorder.sample(driver, time)?;
        if time > stop || isclose(time, stop) {
            break;
        }
        let next_regular = start + (n_steps + 1) as f64 * interval;
        let mut next = next_regular;
        let next_input_event = inputs
            .as_ref()
            .map_or(f64::INFINITY, |i| i.next_event(time));
        if next > next_input_event && !isclose(next, next_input_event) {
            next = next_input_event;
        }
        let next_time_event = driver.next_event_time();
        if let Some(te) = next_time_event
            && next > te
            && !isclose(next, te)
        {
            next = te;
        }
        if next > stop && !isclose(next, stop) {
            next = stop;
        }
        let input_event = isclose(next, next_input_event);
        let time_event = next_time_event.is_some_and(|te| isclose(next, te));

        let a = driver.advance(next)?;
        time = a.time;
        if let Some(inp) = &inputs {
            inp.apply_continuous(driver, time)?;
        }
        if isclose(time, next_regular) {
            n_steps += 1;
            events = 0;
        }
        let (step_event, terminate) = driver.completed_integrator_step()?;
        if terminate {
            warnings.push(format!("the FMU terminated the simulation at t = {time}"));
            break;
        }
        if input_event || time_event || a.state_event || step_event {
            events += 1;
            if events > crate::limits::MAX_EVENTS_PER_STEP {
                return Err(Error::Events {
                    time,
                    message: format!(
                        "more than {} events before the output point t = {next_regular}: the events do not settle",
                        crate::limits::MAX_EVENTS_PER_STEP
                    ),
                    log: driver.last_log(),
                });
            }
            if a.state_event || step_event {
                chatter.event(time, || driver.last_log())?;
            }
            recorder.sample(driver, time)?;
            driver.enter_event_mode()?;
            if input_event && let Some(inp) = &inputs {
                inp.apply(driver, time, true)?;
            }
            driver.finish_event()?;
            if driver.terminated() {
                warnings.push(format!("the FMU terminated the simulation at t = {time}"));
                break;
            }
        }
    }
    driver.terminate()?;
    Ok(recorder.finish(warnings))
}
