// SPDX-License-Identifier: MIT OR Apache-2.0
//! The `visphere` command line: a thin `main` over [`cli::run`].

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(code) => code.into(),
        Err(error) => {
            eprintln!("visphere: error: {error:#}");
            cli::Exit::Failure.into()
        }
    }
}
