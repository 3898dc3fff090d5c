//! Reading Markdown for the documentation tests: inline links and the
//! anchors mdBook gives headings.

/// The targets of the inline links `[text](target)` of a Markdown text, with
/// their 1-based line numbers (links inside fenced code blocks are left out).
pub fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut in_code = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if in_code {
            continue;
        }
        let mut rest = line;
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            out.push((i + 1, after[..end].to_string()));
            rest = &after[end..];
        }
    }
    out
}

/// The anchors of a page's headings as mdBook writes them: lower case,
/// spaces as `-`, only letters, digits, `-` and `_` kept; a repeated heading
/// gets `-1`, `-2`, ...
pub fn anchors(text: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut in_code = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
            continue;
        }
        let Some(heading) = line.strip_prefix('#') else {
            continue;
        };
        if in_code {
            continue;
        }
        let heading = heading.trim_start_matches('#').trim();
        let id: String = heading
            .chars()
            .filter_map(|c| match c {
                ' ' => Some('-'),
                c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c.to_ascii_lowercase()),
                _ => None,
            })
            .collect();
        let repeats = out
            .iter()
            .filter(|a| {
                *a == &id
                    || a.strip_prefix(&format!("{id}-"))
                        .is_some_and(|n| n.parse::<u32>().is_ok())
            })
            .count();
        out.push(if repeats == 0 {
            id
        } else {
            format!("{id}-{repeats}")
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_and_anchors() {
        let text = "# Two words\nsee [a](docs/a.md) and [b](../b.md#x)\n```\n[no](c.md)\n```\n## `qimpc-cosim info`\n## Two words";
        assert_eq!(
            links(text),
            [(2, "docs/a.md".to_string()), (2, "../b.md#x".to_string())]
        );
        assert_eq!(
            anchors(text),
            ["two-words", "qimpc-cosim-info", "two-words-1"]
        );
    }
}
