//! Writing to stdout from a command-line program: a closed pipe
//! (`newheel ... | head`) ends output quietly rather than as an error.

use anyhow::Result;

/// Writes `text` and a newline to stdout. A closed pipe is not an error.
///
/// # Errors
///
/// Any other write error.
pub fn emit(text: &str) -> Result<()> {
    print_line(text).map(|_| ())
}

/// Writes `text` and a newline to stdout. `Ok(false)` if stdout is closed
/// (`newheel ... | head`), so that a long-running command can stop.
///
/// # Errors
///
/// Any write error but a closed pipe.
pub fn print_line(text: &str) -> Result<bool> {
    write_stdout(format_args!("{text}\n"))
}

/// Rewrites the current terminal line with `text` (carriage return, text,
/// clear to the end of the line), without a newline.
///
/// # Errors
///
/// As [`print_line`].
pub fn print_inline(text: &str) -> Result<bool> {
    write_stdout(format_args!("\r{text}\x1b[K"))
}

fn write_stdout(args: std::fmt::Arguments<'_>) -> Result<bool> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match out.write_fmt(args).and_then(|()| out.flush()) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
        Err(e) => Err(anyhow::Error::new(e).context("writing to stdout")),
    }
}
