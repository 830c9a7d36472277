//! `flyover`: the command line of the virtual fly-over. `flyover run` reads a scan (or makes a phantom),
//! runs every stage with a spinner per stage, writes the outputs, `report.json` and `report.html`, and
//! ends with a table of stage timings, peak memory and coverage; `flyover segment|centerline|…|coverage`
//! run the stages up to that one. Every stage's artifact is cached in the output folder and reused. Errors: one line naming what failed and
//! why, then any further causes, and a non-zero exit code.

mod args;
mod base64;
mod html;
mod progress;
mod run;
mod summary;

use std::process::ExitCode;

use clap::Parser;

use crate::args::Cli;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let (args, until) = cli.command.split();
    let outcome = run::run(args, until);
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprint!("{}", error_lines(&error));
            ExitCode::FAILURE
        }
    }
}

/// `error: <what failed>`, then one `  caused by: ..` line per cause not already spelled out in the
/// line above (the pipeline's messages quote their source, so a plain chain would repeat it).
fn error_lines(error: &anyhow::Error) -> String {
    let mut chain = error.chain().map(ToString::to_string);
    let mut out = format!("error: {}\n", chain.next().unwrap_or_default());
    let mut above = out.clone();
    for cause in chain {
        if !above.contains(&cause) {
            out += &format!("  caused by: {cause}\n");
            above = cause;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Leaf;
    impl std::fmt::Display for Leaf {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("no such file")
        }
    }
    impl std::error::Error for Leaf {}

    #[test]
    fn causes_already_quoted_are_not_repeated() {
        let quoted = anyhow::Error::new(Leaf).context("cannot read scan a.nii: no such file");
        assert_eq!(error_lines(&quoted), "error: cannot read scan a.nii: no such file\n");
        let fresh = anyhow::Error::new(Leaf).context("writing report.html").context("flyover run");
        assert_eq!(
            error_lines(&fresh),
            "error: flyover run\n  caused by: writing report.html\n  caused by: no such file\n"
        );
    }
}
