//! Progress of a run: on a terminal, a bar per stage (indicatif) with simulated time, particles
//! in the bin, discharged mass and the stage's ETA; otherwise a plain line every few seconds;
//! nothing with `--quiet`.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Steps of the bar (the stage's completed fraction times this).
const TICKS: u64 = 1000;
/// Interval between plain lines when stderr is not a terminal.
const LINE_INTERVAL: Duration = Duration::from_secs(2);

/// What the progress shows at one moment.
#[derive(Debug, Clone, Copy)]
pub struct Status<'a> {
    /// Stage index.
    pub stage: usize,
    /// Stage kind ("Fill", ...).
    pub kind: &'a str,
    /// Completed fraction of the stage (by its own measure), 0 to 1.
    pub fraction: f64,
    /// Simulated time, s.
    pub time_s: f64,
    /// Particles in the simulation.
    pub particles: usize,
    /// Discharged mass, kg.
    pub discharged_kg: f64,
    /// Kinetic energy, J.
    pub kinetic_energy_j: f64,
}

/// The progress display.
pub struct Progress {
    quiet: bool,
    bar: Option<(usize, ProgressBar)>,
    terminal: bool,
    started: Instant,
    last_line: Instant,
}

impl Progress {
    /// A display: a bar on a terminal, plain lines elsewhere, nothing when `quiet`.
    pub fn new(quiet: bool) -> Progress {
        Progress {
            quiet,
            bar: None,
            terminal: std::io::stderr().is_terminal(),
            started: Instant::now(),
            last_line: Instant::now(),
        }
    }

    /// Shows the current status.
    pub fn update(&mut self, s: &Status) {
        if self.quiet {
            return;
        }
        let msg = format!(
            "t = {:.4} s  particles {}  discharged {:.4} kg  KE {:.2e} J",
            s.time_s, s.particles, s.discharged_kg, s.kinetic_energy_j
        );
        if !self.terminal {
            if self.last_line.elapsed() >= LINE_INTERVAL {
                self.last_line = Instant::now();
                eprintln!(
                    "[{:>7.1} s] stage {} ({}) {:>5.1}%  {msg}",
                    self.started.elapsed().as_secs_f64(),
                    s.stage,
                    s.kind,
                    100.0 * s.fraction.clamp(0.0, 1.0)
                );
            }
            return;
        }
        if self.bar.as_ref().map(|b| b.0) != Some(s.stage) {
            if let Some((_, b)) = self.bar.take() {
                b.finish();
            }
            let b = ProgressBar::with_draw_target(Some(TICKS), ProgressDrawTarget::stderr_with_hz(5));
            let style = ProgressStyle::with_template("{prefix:>16} [{bar:30}] {percent:>3}% {msg}  ETA {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> ");
            b.set_style(style);
            b.set_prefix(format!("stage {} {}", s.stage, s.kind));
            self.bar = Some((s.stage, b));
        }
        if let Some((_, b)) = &self.bar {
            b.set_position((s.fraction.clamp(0.0, 1.0) * TICKS as f64) as u64);
            b.set_message(msg);
        }
    }

    /// Ends the display (leaves the last bar on screen).
    pub fn finish(&mut self) {
        if let Some((_, b)) = self.bar.take() {
            b.finish();
        }
    }
}
