//! `hull_controller._native`: the Python package's native part.
//!
//! One class, `NativeHull`: a `hull_cli::run::Connection` (the crate's driver with the 20 ms
//! command spacing) over the Pi's I2C bus or over the in-process virtual hull, running the
//! `hull` command line's commands and returning their results as the CLI's JSON objects
//! (cli/README.md, "JSON"). The pure-Python part (`hull_controller/__init__.py`) turns those
//! into typed objects and the failures into its exceptions.

use clap::Parser;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use hull_cli::cli::ShellLine;
use hull_cli::errors::Failure;
use hull_cli::run::{Connection, Output};
use hull_cli::sim::VirtualHull;
use hull_controller::wire::response::{FixType, Gps, Position};

type BoxClock = Box<dyn FnMut() -> u32 + Send>;

enum Backend {
    Virtual(Connection<VirtualHull, BoxClock, VirtualHull>, VirtualHull),
    #[cfg(target_os = "linux")]
    Bus(Connection<linux_embedded_hal::I2cdev, BoxClock, linux_embedded_hal::Delay>),
}

/// The driver on a bus or on the virtual hull.
#[pyclass(unsendable, module = "hull_controller._native")]
struct NativeHull {
    backend: Backend,
}

/// Raises the Python exception of `hull_controller.errors` that the failure's cause names.
fn raise(py: Python<'_>, f: Failure) -> PyErr {
    let class = match f.cause {
        "usage" | "invalid_input" => "InvalidArgument",
        "open" | "i2c" | "io" => "BusError",
        "pec" => "PecError",
        "not_ready" => "NotReadyError",
        "unsupported" => "UnsupportedError",
        "refused" => "RejectedError",
        "unexpected_response" => "UnexpectedResponseError",
        _ => "ProtocolError",
    };
    let made = (|| -> PyResult<PyErr> {
        let module = py.import("hull_controller.errors")?;
        let exc =
            module
                .getattr(class)?
                .call1((f.message.clone(), f.hint.clone(), f.cause, f.code))?;
        Ok(PyErr::from_value(exc))
    })();
    made.unwrap_or_else(|e| e)
}

fn run_on<I, C, D>(
    py: Python<'_>,
    s: &mut Connection<I, C, D>,
    argv: Vec<String>,
) -> PyResult<Vec<String>>
where
    I: embedded_hal::i2c::I2c,
    C: hull_controller::driver::Clock,
    D: embedded_hal::delay::DelayNs,
{
    let line = ShellLine::try_parse_from(&argv).map_err(|e| {
        let text = e.render().to_string();
        let first = text.lines().next().unwrap_or("bad arguments");
        raise(py, Failure::usage(first.trim_start_matches("error: ")))
    })?;
    let mut buf = Vec::new();
    let mut out = Output {
        json: true,
        out: &mut buf,
    };
    s.run(&line.command, &mut out).map_err(|f| raise(py, f))?;
    let text = String::from_utf8(buf).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(text.lines().map(String::from).collect())
}

#[pymethods]
impl NativeHull {
    /// The controller at `address` on the I2C bus device `path`.
    #[staticmethod]
    fn open(py: Python<'_>, path: String, address: u8, pec: bool) -> PyResult<NativeHull> {
        #[cfg(target_os = "linux")]
        {
            let i2c = linux_embedded_hal::I2cdev::new(&path).map_err(|e| {
                raise(
                    py,
                    hull_cli::errors::open_failure(&path, &std::io::Error::from(e)),
                )
            })?;
            let start = std::time::Instant::now();
            let clock: BoxClock = Box::new(move || start.elapsed().as_millis() as u32);
            Ok(NativeHull {
                backend: Backend::Bus(Connection::new(
                    i2c,
                    address,
                    pec,
                    clock,
                    linux_embedded_hal::Delay,
                )),
            })
        }
        #[cfg(not(target_os = "linux"))]
        {
            let _ = (address, pec);
            Err(raise(
                py,
                Failure::bus(format!("cannot open {path}: I2C needs Linux's i2c-dev"))
                    .because("open"),
            ))
        }
    }

    /// A fresh virtual hull (powered on at 0 ms), the driver talking to it at `address`.
    #[staticmethod]
    fn virtual_hull(address: u8, pec: bool) -> NativeHull {
        let vh = VirtualHull::new();
        let c = vh.clock();
        let clock: BoxClock = Box::new(c);
        NativeHull {
            backend: Backend::Virtual(
                Connection::new(vh.clone(), address, pec, clock, vh.clone()),
                vh,
            ),
        }
    }

    /// Runs one `hull` command line (without the program name and global options): the
    /// JSON objects it printed, one a string.
    fn run(&mut self, py: Python<'_>, argv: Vec<String>) -> PyResult<Vec<String>> {
        match &mut self.backend {
            Backend::Virtual(s, _) => run_on(py, s, argv),
            #[cfg(target_os = "linux")]
            Backend::Bus(s) => run_on(py, s, argv),
        }
    }

    /// True on the virtual hull.
    fn is_virtual(&self) -> bool {
        matches!(self.backend, Backend::Virtual(..))
    }

    /// Virtual hull: lets `ms` of simulated time pass.
    fn advance(&self, ms: u64) -> PyResult<()> {
        self.sim()?.advance_ms(ms);
        Ok(())
    }

    /// Virtual hull: the simulated time in ms since power-on.
    fn now_ms(&self) -> PyResult<u64> {
        Ok(self.sim()?.now_ms())
    }

    /// Virtual hull: the board as JSON: `duty` (left, right, rotate, elevate: signed PWM
    /// duty), `outputs` (laser, ir, cannon, front, rear, relay: bool), `battery_raw`,
    /// `watchdog_feeds`.
    fn board(&self) -> PyResult<String> {
        let b = self.sim()?.board();
        let l = b.levels;
        Ok(serde_json::json!({
            "duty": { "left": b.duty[0], "right": b.duty[1], "rotate": b.duty[2], "elevate": b.duty[3] },
            "outputs": {
                "laser": l[0], "ir": l[1], "cannon": l[2], "front": l[3], "rear": l[4], "relay": l[5],
            },
            "battery_raw": b.battery_raw,
            "watchdog_feeds": b.feeds,
        })
        .to_string())
    }

    /// Virtual hull: what the battery ADC reads from now on (0..=1023).
    fn set_battery_raw(&self, raw: u16) -> PyResult<()> {
        if raw > 1023 {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "battery_raw {raw} is outside 0..=1023"
            )));
        }
        self.sim()?.with_board_mut(|b| b.battery_raw = Some(raw));
        Ok(())
    }

    /// Virtual hull: what the position source reports (`None`: no source).
    fn set_position(&self, position: Option<(i16, i16)>) -> PyResult<()> {
        self.sim()?
            .with_board_mut(|b| b.position = position.map(|(x, y)| Position { x, y }));
        Ok(())
    }

    /// Virtual hull: what the GPS reports, in 0xE3's units (`None`: no receiver).
    fn set_gps(&self, gps: Option<(i16, i16, i16, u8, u8)>) -> PyResult<()> {
        if let Some((_, _, _, fix, _)) = gps {
            if fix > 2 {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "fix {fix} is outside 0..=2"
                )));
            }
        }
        self.sim()?.with_board_mut(|b| {
            b.gps = gps.map(|(lat, lon, alt, fix, sats)| Gps {
                lat_centideg: lat,
                lon_centideg: lon,
                alt_m: alt,
                fix: FixType::from(fix),
                satellites: sats,
            })
        });
        Ok(())
    }
}

impl NativeHull {
    fn sim(&self) -> PyResult<&VirtualHull> {
        match &self.backend {
            Backend::Virtual(_, vh) => Ok(vh),
            #[cfg(target_os = "linux")]
            Backend::Bus(_) => Err(PyRuntimeError::new_err(
                "only the virtual hull has a simulated clock and board",
            )),
        }
    }
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<NativeHull>()?;
    Ok(())
}
