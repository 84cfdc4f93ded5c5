fn main() -> std::process::ExitCode {
    let cli = match pyramidbench::cli::parse_args() {
        Ok(c) => c,
        // Help and version go to stdout as clap prints them; bad arguments get one line.
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            eprintln!("error: {}", pyramidbench::cli::clap_one_line(&e));
            return std::process::ExitCode::from(2);
        }
    };
    match pyramidbench::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", pyramidbench::errors::one_line(&e));
            std::process::ExitCode::FAILURE
        }
    }
}
