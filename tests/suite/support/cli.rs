//! Running the `padgrip` binary from a test: a thin layer over
//! `std::process::Command` with the few assertions the CLI tests use (exit
//! status, captured output) and an optional timeout. It replaces a
//! dev-dependency whose feature set forced part of the release dependency
//! tree to be compiled a second time for `cargo test --release`.

use std::ffi::OsStr;
use std::io;
use std::path::Path;
use std::process::{self, Output, Stdio};
use std::time::{Duration, Instant};

/// The binary under test, built by cargo for this test run.
pub fn padgrip() -> Command {
    Command::from_std(process::Command::new(env!("CARGO_BIN_EXE_padgrip")))
}

/// A command to run once, with its output captured.
pub struct Command {
    inner: process::Command,
    timeout: Option<Duration>,
}

impl Command {
    pub fn from_std(inner: process::Command) -> Self {
        Command {
            inner,
            timeout: None,
        }
    }

    pub fn arg(&mut self, a: impl AsRef<OsStr>) -> &mut Self {
        self.inner.arg(a);
        self
    }

    pub fn args<I, S>(&mut self, args: I) -> &mut Self
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        self.inner.args(args);
        self
    }

    pub fn current_dir(&mut self, dir: impl AsRef<Path>) -> &mut Self {
        self.inner.current_dir(dir);
        self
    }

    /// Kill the process and fail the test if it runs longer than `t`.
    pub fn timeout(&mut self, t: Duration) -> &mut Self {
        self.timeout = Some(t);
        self
    }

    /// Run to completion (stdin closed), capturing stdout and stderr.
    pub fn output(&mut self) -> io::Result<Output> {
        self.inner
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let Some(limit) = self.timeout else {
            return self.inner.output();
        };
        let mut child = self.inner.spawn()?;
        // Drain both pipes on threads so a chatty child cannot block on a
        // full pipe while we wait for it.
        let drain = |r: Option<Box<dyn io::Read + Send>>| {
            std::thread::spawn(move || {
                let mut buf = Vec::new();
                if let Some(mut r) = r {
                    let _ = r.read_to_end(&mut buf);
                }
                buf
            })
        };
        let out = drain(child.stdout.take().map(|s| Box::new(s) as _));
        let err = drain(child.stderr.take().map(|s| Box::new(s) as _));
        let start = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait()? {
                break s;
            }
            if start.elapsed() > limit {
                let _ = child.kill();
                let _ = child.wait();
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    format!("{:?} ran longer than {limit:?}", self.inner),
                ));
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        Ok(Output {
            status,
            stdout: out.join().expect("stdout reader"),
            stderr: err.join().expect("stderr reader"),
        })
    }

    /// Run it and keep the result for the assertions below.
    pub fn assert(&mut self) -> Assert {
        let output = self
            .output()
            .unwrap_or_else(|e| panic!("could not run {:?}: {e}", self.inner));
        Assert {
            what: format!("{:?}", self.inner),
            output,
        }
    }
}

/// A finished command: assertions on its exit status, then its output.
pub struct Assert {
    what: String,
    output: Output,
}

impl Assert {
    fn report(&self) -> String {
        format!(
            "{}\nexit: {:?}\n--- stdout\n{}\n--- stderr\n{}",
            self.what,
            self.output.status.code(),
            String::from_utf8_lossy(&self.output.stdout),
            String::from_utf8_lossy(&self.output.stderr)
        )
    }

    /// Exit status 0.
    pub fn success(self) -> Self {
        assert!(
            self.output.status.success(),
            "expected success\n{}",
            self.report()
        );
        self
    }

    /// Exactly this exit code.
    pub fn code(self, code: i32) -> Self {
        assert_eq!(
            self.output.status.code(),
            Some(code),
            "expected exit {code}\n{}",
            self.report()
        );
        self
    }

    pub fn get_output(&self) -> &Output {
        &self.output
    }
}

/// Execute the bundled plan `plans/NAME` on the simulator with `--log` into
/// a temp dir; the run must exit 0 and leave the log as the only file there
/// (no partial file behind). Returns the MCAP log's bytes.
pub fn run_log(name: &str) -> Vec<u8> {
    let dir = super::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let out = padgrip()
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .arg("execute")
        .arg("-q")
        .arg(Path::new("plans").join(name))
        .arg("--log")
        .arg(&log)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "{left:?}");
    std::fs::read(&log).unwrap()
}
