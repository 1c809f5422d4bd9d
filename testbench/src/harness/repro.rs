//! Repro lines: the whole `pmsim` command that reproduces a run (scene, recording, every option
//! that differs from its default), quoted for a POSIX shell so that it pastes as printed. Each
//! cosim command builds its own from its arguments (`command_line` of its args struct), and the
//! mismatch report prints it (`crate::harness::report`); `testbench/tests/repro.rs` runs a
//! printed line and checks that it fails at the same cycle.

use std::fmt;
use std::path::Path;

/// A command line being built, word by word.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CommandLine {
    words: Vec<String>,
}

impl CommandLine {
    /// `pmsim` and its subcommand words (`["cosim", "frame"]`).
    pub fn pmsim(sub: &[&str]) -> Self {
        let mut words = vec!["pmsim".to_string()];
        words.extend(sub.iter().map(|s| s.to_string()));
        CommandLine { words }
    }

    /// A positional argument.
    pub fn arg(mut self, v: impl fmt::Display) -> Self {
        self.words.push(v.to_string());
        self
    }

    /// A path argument.
    pub fn path(self, p: &Path) -> Self {
        self.arg(p.display())
    }

    /// `flag value`.
    pub fn opt(mut self, flag: &str, v: impl fmt::Display) -> Self {
        self.words.push(flag.to_string());
        self.words.push(v.to_string());
        self
    }

    /// `flag value` when there is a value.
    pub fn opt_some<T: fmt::Display>(self, flag: &str, v: Option<T>) -> Self {
        match v {
            Some(v) => self.opt(flag, v),
            None => self,
        }
    }

    /// `flag value` unless the value is the default.
    pub fn opt_ne<T: fmt::Display + PartialEq>(self, flag: &str, v: T, default: T) -> Self {
        if v == default {
            self
        } else {
            self.opt(flag, v)
        }
    }

    /// `flag value` once per value (a repeatable flag).
    pub fn opts<T: fmt::Display>(self, flag: &str, vs: impl IntoIterator<Item = T>) -> Self {
        vs.into_iter().fold(self, |c, v| c.opt(flag, v))
    }

    /// A switch.
    pub fn switch(mut self, flag: &str, on: bool) -> Self {
        if on {
            self.words.push(flag.to_string());
        }
        self
    }

    /// The words, unquoted (what a test passes to `Command::args`, after the `pmsim`).
    pub fn words(&self) -> &[String] {
        &self.words
    }
}

impl fmt::Display for CommandLine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let quoted: Vec<String> = self
            .words
            .iter()
            .map(|w| {
                shlex::try_quote(w)
                    .map(|q| q.into_owned())
                    // A NUL cannot be in an argument at all; shown as is.
                    .unwrap_or_else(|_| w.clone())
            })
            .collect();
        write!(f, "{}", quoted.join(" "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_are_quoted_for_the_shell_and_parse_back() {
        let c = CommandLine::pmsim(&["cosim", "frame"])
            .path(Path::new("my scenes/box.toml"))
            .opt("--size", "32x32")
            .opts("--set", ["a=1", "b='x'"])
            .opt_ne("--seed", 1, 1)
            .opt_ne("--group", 4, 2)
            .opt_some::<u32>("--tiles", None)
            .switch("--double", true)
            .switch("--no-fifo-compare", false);
        let s = c.to_string();
        assert_eq!(shlex::split(&s).unwrap(), c.words());
        assert!(s.contains("'my scenes/box.toml'"), "{s}");
        assert!(s.contains("--group 4") && !s.contains("--seed"), "{s}");
        assert!(s.ends_with("--double"), "{s}");
    }
}
