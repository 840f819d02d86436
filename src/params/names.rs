//! ROS 2 names: the one validator of topic names and name tokens, used by the topic
//! parameters and by the `--ros-args` remapping rules (`crate::ros::args`).
//!
//! The rules are those of the ROS 2 design article "Topic and Service name mapping to
//! DDS" (<https://design.ros2.org/articles/topic_and_service_names.html>): tokens of
//! letters, digits and underscores separated by `/`, no token starting with a digit, no
//! empty token (`//`), no repeated underscores, no trailing `/`, and `~` only as the
//! first character, followed by `/` (the node's private namespace). Substitutions
//! (`{node}`) are not supported and are refused.

/// Checks one name token (a namespace part, a node name, a topic part).
///
/// # Errors
/// Why the token is not valid, in words.
pub(crate) fn check_token(token: &str) -> Result<(), String> {
    let Some(first) = token.chars().next() else {
        return Err("empty name token (repeated or trailing '/')".into());
    };
    if first.is_ascii_digit() {
        return Err("a token must not start with a digit".into());
    }
    if let Some(c) = token
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Err(format!(
            "character {c:?} is not allowed (only letters, digits and '_')"
        ));
    }
    if token.contains("__") {
        return Err("repeated underscores are not allowed".into());
    }
    Ok(())
}

/// Checks a topic name as a user writes it: relative (`ins/velocity`), absolute
/// (`/ins/velocity`) or private (`~/velocity`, `~`).
///
/// # Errors
/// Why the name is not valid, naming it.
pub(crate) fn check_topic(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("must be a non-empty ROS topic name".into());
    }
    let bad = |why: &str| Err(format!("{name:?} is not a valid ROS topic name: {why}"));
    if name.contains(['{', '}']) {
        return bad("substitutions ('{...}') are not supported");
    }
    if name.chars().skip(1).any(|c| c == '~') {
        return bad("'~' may only be the first character");
    }
    let body = match name.strip_prefix('~') {
        Some("") => return Ok(()),
        Some(rest) => match rest.strip_prefix('/') {
            Some(rest) => rest,
            None => return bad("'~' must be followed by '/'"),
        },
        None => name.strip_prefix('/').unwrap_or(name),
    };
    if name.ends_with('/') {
        return bad("it must not end with '/'");
    }
    for token in body.split('/') {
        check_token(token).or_else(|why| bad(&why))?;
    }
    Ok(())
}

/// A topic name checked as ROS 2 names are, or the empty string (an optional input that is off).
///
/// # Errors
/// As the topic check for a non-empty name.
pub fn check_optional_topic(name: &str) -> Result<(), String> {
    if name.is_empty() {
        Ok(())
    } else {
        check_topic(name)
    }
}

/// Checks an IP address a server binds to (IPv4 `127.0.0.1` or IPv6 `::1`).
///
/// # Errors
/// Why the text is not an IP address.
pub fn check_ip_address(text: &str) -> Result<(), String> {
    text.parse::<std::net::IpAddr>()
        .map(|_| ())
        .map_err(|_| format!("'{text}' is not an IP address (e.g. 127.0.0.1 or ::1)"))
}
