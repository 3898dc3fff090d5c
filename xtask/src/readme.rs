//! The shell commands of the README: every line of its fenced `sh` blocks,
//! continuation lines (`\` at the end) joined, comments dropped, and
//! `a && b` split into its commands. xtask's tests parse the `cargo xtask`
//! ones; `tests/tests/repo_standalone.rs` (which includes this file) runs
//! the others.

/// One command of the README.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadmeCommand {
    /// The README line it starts on (1-based).
    pub line: usize,
    /// The command as written (comment and continuations removed).
    pub text: String,
    /// Its words, quotes removed as `sh` removes them.
    pub words: Vec<String>,
}

/// The commands of the fenced `sh` blocks of `readme`, in order.
pub fn commands(readme: &str) -> Vec<ReadmeCommand> {
    let mut out = Vec::new();
    let mut in_sh = false;
    let mut pending: Option<(usize, String)> = None;
    for (i, line) in readme.lines().enumerate() {
        let fence = line.trim_start();
        if fence.starts_with("```") {
            in_sh = !in_sh && fence.trim_start_matches('`').trim() == "sh";
            continue;
        }
        if !in_sh {
            continue;
        }
        let (start, mut text) = pending.take().unwrap_or((i + 1, String::new()));
        text.push_str(line.trim());
        if let Some(head) = text.strip_suffix('\\') {
            pending = Some((start, format!("{} ", head.trim_end())));
            continue;
        }
        let words = split(&text);
        let mut command: Vec<String> = Vec::new();
        for w in words.into_iter().chain([String::from("&&")]) {
            if w == "&&" {
                if !command.is_empty() {
                    out.push(ReadmeCommand {
                        line: start,
                        text: command.join(" "),
                        words: std::mem::take(&mut command),
                    });
                }
            } else {
                command.push(w);
            }
        }
    }
    out
}

/// The words of one shell line: split at blanks outside quotes, `'...'`
/// and `"..."` unquoted, a `#` that starts a word ends the line.
fn split(line: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut started = false;
    let mut quote: Option<char> = None;
    for c in line.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), c) => word.push(c),
            (None, '\'' | '"') => {
                quote = Some(c);
                started = true;
            }
            (None, '#') if !started => break,
            (None, c) if c.is_whitespace() => {
                if started {
                    words.push(std::mem::take(&mut word));
                    started = false;
                }
            }
            (None, c) => {
                word.push(c);
                started = true;
            }
        }
    }
    if started {
        words.push(word);
    }
    words
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sh_blocks_are_read_as_a_shell_reads_them() {
        let readme = "text\n```sh\ncargo xtask demo    # the demo\n\
                      pip install matplotlib 'ray>=2.9' # optional\n\
                      a --x 1 \\\n    --y 2   # joined\n\
                      python3 -m venv v && v/bin/pip install p\n```\n\
                      ```python\nnot = 'sh'\n```\n";
        let c = commands(readme);
        let words: Vec<Vec<String>> = c.iter().map(|c| c.words.clone()).collect();
        let w = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(
            words,
            [
                w(&["cargo", "xtask", "demo"]),
                w(&["pip", "install", "matplotlib", "ray>=2.9"]),
                w(&["a", "--x", "1", "--y", "2"]),
                w(&["python3", "-m", "venv", "v"]),
                w(&["v/bin/pip", "install", "p"]),
            ]
        );
        assert_eq!(
            c.iter().map(|c| c.line).collect::<Vec<_>>(),
            [3, 4, 5, 7, 7]
        );
    }
}
