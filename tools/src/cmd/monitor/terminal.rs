//! The terminal of the live view: raw mode on the alternate screen while it lives, restored when
//! it is dropped (also on an error), and the keys pressed since the last look.

use std::io::Stdout;
use std::time::Duration;

use crossterm::event::{self, Event, KeyEvent, KeyEventKind};
use crossterm::execute;
use crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;

use super::dashboard::Dashboard;
use super::ui;
use crate::error::ToolError;

fn io(what: &str) -> impl FnOnce(std::io::Error) -> ToolError + '_ {
    move |source| ToolError::Io {
        what: format!("the live view's terminal: {what}"),
        source,
    }
}

/// Bad usage unless stdout is a terminal (checked before anything is opened or brought up).
pub fn require_terminal() -> Result<(), ToolError> {
    use std::io::IsTerminal;
    if std::io::stdout().is_terminal() {
        Ok(())
    } else {
        Err(ToolError::Usage(
            "the live view needs a terminal on stdout (it is a pipe or a file)".into(),
        ))
    }
}

/// The live view's terminal (see the module docs).
pub struct LiveTerminal {
    terminal: Terminal<CrosstermBackend<Stdout>>,
}

impl LiveTerminal {
    /// Take over the terminal on stdout; fails when stdout is not a terminal.
    pub fn open() -> Result<Self, ToolError> {
        require_terminal()?;
        enable_raw_mode().map_err(io("raw mode"))?;
        let mut stdout = std::io::stdout();
        if let Err(e) = execute!(stdout, EnterAlternateScreen) {
            let _ = disable_raw_mode();
            return Err(io("alternate screen")(e));
        }
        let terminal = Terminal::new(CrosstermBackend::new(stdout));
        match terminal {
            Ok(mut terminal) => {
                let _ = terminal.hide_cursor();
                Ok(Self { terminal })
            }
            Err(e) => {
                let _ = execute!(std::io::stdout(), LeaveAlternateScreen);
                let _ = disable_raw_mode();
                Err(io("size")(e))
            }
        }
    }

    /// Draw `d` (at the terminal's size now).
    pub fn draw(&mut self, d: &Dashboard) -> Result<(), ToolError> {
        self.terminal
            .draw(|frame| ui::draw(frame, d))
            .map(|_| ())
            .map_err(io("drawing"))
    }

    /// Apply every key pressed since the last call to `d`; `true` when one asked to quit.
    /// A resize needs nothing: the next draw takes the new size.
    pub fn keys(&mut self, d: &mut Dashboard) -> Result<bool, ToolError> {
        let mut quit = false;
        while event::poll(Duration::ZERO).map_err(io("reading keys"))? {
            if let Event::Key(
                key @ KeyEvent {
                    kind: KeyEventKind::Press,
                    ..
                },
            ) = event::read().map_err(io("reading keys"))?
            {
                quit |= d.key(key);
            }
        }
        Ok(quit)
    }
}

impl Drop for LiveTerminal {
    fn drop(&mut self) {
        let _ = self.terminal.show_cursor();
        let _ = execute!(self.terminal.backend_mut(), LeaveAlternateScreen);
        let _ = disable_raw_mode();
    }
}
