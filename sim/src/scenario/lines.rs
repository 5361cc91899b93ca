//! Finding the line of a field in scenario text, so that validation errors (which see the
//! parsed values, not the text) still point at the right place.

/// 1-based line of a byte offset.
pub(super) fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Finds the line of a dotted field: `section.key`, a top-level `key`, or an element of an
/// array of tables, `section.list[k].key` / `list[k].key`, written either as `[[section.list]]`
/// headers or as an inline array of `{ ... }` tables. Falls back to the element's line when
/// the key itself is absent (a missing alternative), and to `None` when nothing matches.
pub(super) fn line_of_field(text: &str, dotted: &str) -> Option<usize> {
    if let Some((table, rest)) = dotted.split_once('[') {
        let (index, key) = rest.split_once(']')?;
        let index: usize = index.parse().ok()?;
        let key = key.strip_prefix('.').unwrap_or(key);
        return line_in_array_of_tables(text, table, index, key)
            .or_else(|| line_in_inline_array(text, table, index, key))
            .or_else(|| line_of_field(text, table));
    }
    let (section, key) = match dotted.rsplit_once('.') {
        Some((s, k)) => (Some(s), k),
        None => (None, dotted),
    };
    let mut current: Option<String> = None;
    let mut section_line = None;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim();
        if let Some(name) = header_name(trimmed) {
            current = Some(name.to_string());
            if current.as_deref() == section && section_line.is_none() {
                section_line = Some(i + 1);
            }
            continue;
        }
        if current.as_deref() == section && key_of(trimmed) == Some(key) {
            return Some(i + 1);
        }
    }
    // A missing field: point at its section.
    section_line
}

/// `[name]` or `[[name]]` → `name`.
fn header_name(trimmed: &str) -> Option<&str> {
    let inner = trimmed.strip_prefix('[')?.split(']').next()?;
    Some(inner.trim_start_matches('[').trim())
}

fn key_of(trimmed: &str) -> Option<&str> {
    if trimmed.starts_with('#') {
        return None;
    }
    trimmed.split_once('=').map(|(k, _)| k.trim())
}

/// The `index`-th `[[table]]` block, and `key` inside it.
fn line_in_array_of_tables(text: &str, table: &str, index: usize, key: &str) -> Option<usize> {
    let header = format!("[[{table}]]");
    let mut seen = 0;
    let mut inside = false;
    let mut block_line = None;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim();
        if trimmed.starts_with('[') {
            if inside {
                break;
            }
            if trimmed.starts_with(&header) {
                if seen == index {
                    inside = true;
                    block_line = Some(i + 1);
                }
                seen += 1;
            }
            continue;
        }
        if inside && key_of(trimmed) == Some(key) {
            return Some(i + 1);
        }
    }
    block_line
}

/// The `index`-th `{ ... }` of an inline array `list = [ {...}, {...} ]`, and `key` inside it.
fn line_in_inline_array(text: &str, table: &str, index: usize, key: &str) -> Option<usize> {
    let (section, list) = match table.rsplit_once('.') {
        Some((s, l)) => (Some(s), l),
        None => (None, table),
    };
    let list_line = match section {
        Some(s) => line_of_field(text, &format!("{s}.{list}"))?,
        None => line_of_field(text, list)?,
    };
    let start: usize = text.lines().take(list_line - 1).map(|l| l.len() + 1).sum();
    let rest = &text[start..];
    let mut open = rest.match_indices('{').map(|(i, _)| i);
    let at = open.nth(index)?;
    let end = rest[at..].find('}').map_or(rest.len(), |e| at + e);
    let element = &rest[at..end];
    let within = element
        .match_indices(key)
        .find(|(i, _)| {
            let after = element[i + key.len()..].trim_start();
            let before = element[..*i].chars().last();
            after.starts_with('=') && before.is_none_or(|c| c == '{' || c == ',' || c == ' ')
        })
        .map_or(at, |(i, _)| at + i);
    Some(line_of_offset(text, start + within))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "id = \"x-v0\"\n[road]\nkind = \"track\"\nsegments = [\n  { straight_m = 10.0 },\n  { radius_m = 5.0, angle_deg = 90.0 },\n]\n[[obstacles]]\ns_m = 1.0\n[[obstacles]]\ns_m = 2.0\nlane = 1\n";

    #[test]
    fn finds_sections_elements_and_keys() {
        assert_eq!(line_of_field(TEXT, "id"), Some(1));
        assert_eq!(line_of_field(TEXT, "road.kind"), Some(3));
        assert_eq!(line_of_field(TEXT, "road.segments"), Some(4));
        assert_eq!(line_of_field(TEXT, "road.segments[0].straight_m"), Some(5));
        assert_eq!(line_of_field(TEXT, "road.segments[1].angle_deg"), Some(6));
        assert_eq!(line_of_field(TEXT, "obstacles[1].lane"), Some(12));
        assert_eq!(line_of_field(TEXT, "obstacles[1].offset_m"), Some(10));
        assert_eq!(line_of_field(TEXT, "obstacles[0].s_m"), Some(9));
        assert_eq!(
            line_of_field(TEXT, "road.radius_m"),
            Some(2),
            "a missing key: its section"
        );
    }
}
