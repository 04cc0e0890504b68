//! A script played in two passes, for a player that cannot link this crate (the RP2040
//! emulation harness, in JavaScript): what a line does never depends on what an earlier one
//! read, so the shared runner ([`crate::play`]) can first list the board primitives a script
//! needs ([`Recorder`]: the [`Step`]s), the player then performs them on its board and keeps
//! their [`Outcome`]s, and the shared runner plays the script again on those outcomes
//! ([`Replay`]), printing its output. [`crate::json`] carries both across as JSON.
//!
//! Both benches are a board that sets its clock (`set clock_ms` is a step) and has no position
//! source or GPS receiver (`set position` and `set gps` print `# skipped (host only): …`).

use std::io;

use crate::play::{play, Bench, BusError};
use crate::script::Cmd;

/// One board primitive: a command as the board performs it, with everything the runner works
/// out applied (the PEC byte appended to the bytes written, read lengths counting it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Step {
    /// The 1-based script line it is for.
    pub line: usize,
    /// [`Cmd::RunMs`], [`Cmd::Write`], [`Cmd::Read`], [`Cmd::WriteRead`], [`Cmd::Outputs`],
    /// [`Cmd::BatteryRaw`] or [`Cmd::ClockMs`].
    pub cmd: Cmd,
    /// Script time after it, in ms: the last `set clock_ms` (0 without one) plus every `run_ms`
    /// since (for a `run_ms`, the time it runs to).
    pub t_ms: u64,
}

/// What performing a [`Step`] gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Done, nothing to report (a run, a setting, an acknowledged write).
    Done,
    /// The bytes a read took.
    Bytes(Vec<u8>),
    /// The transaction was not acknowledged (see [`BusError::Nack`]).
    Nack(Option<usize>),
    /// The `outputs` line.
    Outputs(String),
}

/// Pass 1: records the steps a script needs, at their script lines; reads give zeros.
#[derive(Debug, Default)]
pub struct Recorder {
    /// The steps so far.
    pub steps: Vec<Step>,
    line: usize,
    t_ms: u64,
}

impl Recorder {
    /// The steps `cmds` need.
    pub fn plan(cmds: &[(usize, Cmd)]) -> Vec<Step> {
        let mut rec = Recorder::default();
        play(&mut rec, cmds, &mut io::sink()).expect("recording cannot fail");
        rec.steps
    }

    fn push(&mut self, cmd: Cmd) {
        self.steps.push(Step {
            line: self.line,
            cmd,
            t_ms: self.t_ms,
        });
    }
}

impl Bench for Recorder {
    fn run_ms(&mut self, ms: u32) -> io::Result<()> {
        self.t_ms += u64::from(ms);
        self.push(Cmd::RunMs(ms));
        Ok(())
    }

    fn write(&mut self, bytes: &[u8]) -> io::Result<Result<(), BusError>> {
        self.push(Cmd::Write(bytes.to_vec()));
        Ok(Ok(()))
    }

    fn read(&mut self, n: usize) -> io::Result<Result<Vec<u8>, BusError>> {
        self.push(Cmd::Read(n));
        Ok(Ok(vec![0; n]))
    }

    fn write_read(&mut self, bytes: &[u8], n: usize) -> io::Result<Result<Vec<u8>, BusError>> {
        self.push(Cmd::WriteRead(bytes.to_vec(), n));
        Ok(Ok(vec![0; n]))
    }

    fn outputs(&mut self) -> io::Result<String> {
        self.push(Cmd::Outputs);
        Ok(String::new())
    }

    fn battery_raw(&mut self, raw: u16) -> io::Result<()> {
        self.push(Cmd::BatteryRaw(raw));
        Ok(())
    }

    fn clock_ms(&mut self, ms: u32) -> io::Result<bool> {
        self.t_ms = u64::from(ms);
        self.push(Cmd::ClockMs(ms));
        Ok(true)
    }

    fn line(&mut self, line: usize) {
        self.line = line;
    }
}

/// Pass 2: answers each primitive with the next recorded [`Outcome`], one per [`Step`] of the
/// plan in order. An outcome that cannot be the step's (bytes for a write, or none left) is
/// an error.
#[derive(Debug)]
pub struct Replay {
    outcomes: std::vec::IntoIter<Outcome>,
    line: usize,
}

impl Replay {
    /// A replay of these outcomes.
    pub fn new(outcomes: Vec<Outcome>) -> Replay {
        Replay {
            outcomes: outcomes.into_iter(),
            line: 0,
        }
    }

    /// True when every outcome was used.
    pub fn finished(&self) -> bool {
        self.outcomes.len() == 0
    }

    fn next(&mut self, what: &str) -> io::Result<Outcome> {
        self.outcomes.next().ok_or_else(|| {
            io::Error::other(format!(
                "line {}: no outcome left for its {what}",
                self.line
            ))
        })
    }

    fn mismatch(&self, what: &str, got: &Outcome) -> io::Error {
        io::Error::other(format!(
            "line {}: {got:?} is not an outcome of a {what}",
            self.line
        ))
    }

    fn done(&mut self, what: &str) -> io::Result<()> {
        match self.next(what)? {
            Outcome::Done => Ok(()),
            other => Err(self.mismatch(what, &other)),
        }
    }

    fn bytes(&mut self, what: &str) -> io::Result<Result<Vec<u8>, BusError>> {
        match self.next(what)? {
            Outcome::Bytes(b) => Ok(Ok(b)),
            Outcome::Nack(at) => Ok(Err(BusError::Nack(at))),
            other => Err(self.mismatch(what, &other)),
        }
    }
}

impl Bench for Replay {
    fn run_ms(&mut self, _ms: u32) -> io::Result<()> {
        self.done("run_ms")
    }

    fn write(&mut self, _bytes: &[u8]) -> io::Result<Result<(), BusError>> {
        match self.next("write")? {
            Outcome::Done => Ok(Ok(())),
            Outcome::Nack(at) => Ok(Err(BusError::Nack(at))),
            other => Err(self.mismatch("write", &other)),
        }
    }

    fn read(&mut self, _n: usize) -> io::Result<Result<Vec<u8>, BusError>> {
        self.bytes("read")
    }

    fn write_read(&mut self, _bytes: &[u8], _n: usize) -> io::Result<Result<Vec<u8>, BusError>> {
        self.bytes("write-read")
    }

    fn outputs(&mut self) -> io::Result<String> {
        match self.next("outputs")? {
            Outcome::Outputs(line) => Ok(line),
            other => Err(self.mismatch("outputs", &other)),
        }
    }

    fn battery_raw(&mut self, _raw: u16) -> io::Result<()> {
        self.done("set battery_raw")
    }

    fn clock_ms(&mut self, _ms: u32) -> io::Result<bool> {
        self.done("set clock_ms").map(|()| true)
    }

    fn line(&mut self, line: usize) {
        self.line = line;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::script::parse;

    #[test]
    fn the_plan_has_the_bytes_on_the_bus_and_the_replay_prints_the_output() {
        let cmds = parse(
            "## label\nset clock_ms 10\nrun_ms 5\npec on\nw 20 96\nwr E0 2\npec off\nr 1\n\
             set position 1 2\nset battery_raw 400\noutputs\nw 99",
        )
        .unwrap();
        let crc = |b: &[u8]| crate::script::crc8(b);
        let w = [0x20, 0x96, crc(&[0x10, 0x20, 0x96])];
        let wr = [0xE0, crc(&[0x10, 0xE0])];
        let step = |line, cmd, t_ms| Step { line, cmd, t_ms };
        assert_eq!(
            Recorder::plan(&cmds),
            [
                step(2, Cmd::ClockMs(10), 10),
                step(3, Cmd::RunMs(5), 15),
                step(5, Cmd::Write(w.to_vec()), 15),
                step(6, Cmd::WriteRead(wr.to_vec(), 3), 15),
                step(8, Cmd::Read(1), 15),
                step(10, Cmd::BatteryRaw(400), 15),
                step(11, Cmd::Outputs, 15),
                step(12, Cmd::Write(vec![0x99]), 15),
            ]
        );
        let data = [0xB1, 0x04];
        let mut covered = vec![0x10];
        covered.extend_from_slice(&wr);
        covered.push(0x11);
        covered.extend_from_slice(&data);
        let mut replay = Replay::new(vec![
            Outcome::Done,
            Outcome::Done,
            Outcome::Done,
            Outcome::Bytes(vec![0xB1, 0x04, crc(&covered)]),
            Outcome::Bytes(vec![0x21]),
            Outcome::Done,
            Outcome::Outputs("outputs left=0".into()),
            Outcome::Nack(Some(0)),
        ]);
        let mut out = Vec::new();
        play(&mut replay, &cmds, &mut out).unwrap();
        assert!(replay.finished());
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "## label\n< b1 04\n# pec ok\n< 21\n# skipped (host only): set position 1 2\n\
             outputs left=0\n# bus error: NACK (byte 0)\n"
        );
    }

    #[test]
    fn outcomes_that_do_not_fit_the_plan_are_errors() {
        let cmds = parse("w 20 96\nr 1").unwrap();
        let mut replay = Replay::new(vec![Outcome::Bytes(vec![1])]);
        let e = play(&mut replay, &cmds, &mut io::sink()).unwrap_err();
        assert!(e.to_string().starts_with("line 1: "), "{e}");
        let mut replay = Replay::new(vec![Outcome::Done]);
        let e = play(&mut replay, &cmds, &mut io::sink()).unwrap_err();
        assert_eq!(e.to_string(), "line 2: no outcome left for its read");
    }
}
