//! Key expressions. A cell's cameras are shared by every engine of the cell; each robot has
//! its own joints, clock and engine outputs:
//!
//! | key | kind | from |
//! | --- | --- | --- |
//! | `reflex/<cell>/camera/<camera>/depth` | depth | camera publisher |
//! | `reflex/<cell>/camera/<camera>/baseline` | baseline | camera publisher (empty cell) |
//! | `reflex/<cell>/robot/<robot>/joints` | joints | robot controller |
//! | `reflex/<cell>/robot/<robot>/tick` | tick | lockstep clock (the simulator) |
//! | `reflex/<cell>/robot/<robot>/task` | task | a cell controller (`reflex task`) |
//! | `reflex/<cell>/robot/<robot>/engine/command` | command | `reflex serve` |
//! | `reflex/<cell>/robot/<robot>/engine/events` | event | `reflex serve` |
//! | `reflex/<cell>/robot/<robot>/engine/diagnostics` | diagnostics | `reflex serve` |

use crate::error::{Result, TransportError};

/// Where one engine's messages live.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    /// The cell's name.
    pub cell: String,
    /// The robot's name.
    pub robot: String,
}

/// Checks a name that becomes one chunk of a key expression.
pub fn check_name(what: &str, name: &str) -> Result<()> {
    let bad = name.is_empty()
        || name
            .chars()
            .any(|c| matches!(c, '/' | '*' | '$' | '#' | '?') || c.is_whitespace());
    if bad {
        return Err(TransportError::Request(format!(
            "{what} name '{name}' cannot be a key chunk: give a non-empty name without '/', '*', '$', '#', '?' or spaces"
        )));
    }
    Ok(())
}

impl Keys {
    /// Keys of `robot` in `cell` (names checked).
    pub fn new(cell: &str, robot: &str) -> Result<Self> {
        check_name("cell", cell)?;
        check_name("robot", robot)?;
        Ok(Self {
            cell: cell.into(),
            robot: robot.into(),
        })
    }

    /// A camera's depth frames.
    pub fn depth(&self, camera: &str) -> String {
        format!("reflex/{}/camera/{camera}/depth", self.cell)
    }
    /// A camera's baseline frames.
    pub fn baseline(&self, camera: &str) -> String {
        format!("reflex/{}/camera/{camera}/baseline", self.cell)
    }
    /// Every camera's frames and baselines.
    pub fn cameras(&self) -> String {
        format!("reflex/{}/camera/*/*", self.cell)
    }
    fn robot_key(&self, rest: &str) -> String {
        format!("reflex/{}/robot/{}/{rest}", self.cell, self.robot)
    }
    /// The robot's joint states.
    pub fn joints(&self) -> String {
        self.robot_key("joints")
    }
    /// The lockstep clock.
    pub fn tick(&self) -> String {
        self.robot_key("tick")
    }
    /// A new task for the robot.
    pub fn task(&self) -> String {
        self.robot_key("task")
    }
    /// The engine's commands.
    pub fn command(&self) -> String {
        self.robot_key("engine/command")
    }
    /// The engine's events.
    pub fn events(&self) -> String {
        self.robot_key("engine/events")
    }
    /// The engine's diagnostics.
    pub fn diagnostics(&self) -> String {
        self.robot_key("engine/diagnostics")
    }
    /// Everything the engine publishes.
    pub fn engine_outputs(&self) -> String {
        self.robot_key("engine/*")
    }
    /// Everything of the cell (one subscriber keeps one publisher's messages in order).
    pub fn all(&self) -> String {
        format!("reflex/{}/**", self.cell)
    }
}
