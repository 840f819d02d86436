//! Discovery settings from the ROS 2 environment variables, and the RustDDS participant
//! they give.
//!
//! | variable | values | here |
//! | --- | --- | --- |
//! | `ROS_DOMAIN_ID` | 0..=232 | the DDS domain (default 0) |
//! | `ROS_AUTOMATIC_DISCOVERY_RANGE` | `LOCALHOST`, `SUBNET`, `OFF`, `SYSTEM_DEFAULT` | see [`DiscoveryRange`] |
//! | `ROS_LOCALHOST_ONLY` | `1` | forces `LOCALHOST` (deprecated ROS setting, still honoured) |
//! | `ROS_STATIC_PEERS` | `;`-separated hosts | not supported by RustDDS; a warning |
//!
//! **The default differs from ROS:** with nothing set, ROS discovers on the whole subnet
//! (`SUBNET`); `ins-health` stays on this host (`LOCALHOST`), so that starting it never
//! puts traffic on a network by surprise. Set `ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET` to
//! talk to other machines.
//!
//! `LOCALHOST` restricts the participant to 127.0.0.1 (RustDDS
//! `with_only_networks`): only the loopback interface is used for multicast and only
//! 127.0.0.1 is advertised as a locator, and same-host participants find each other
//! through unicast SPDP to the well-known ports on 127.0.0.1 (RustDDS
//! `same_host_loopback`), which works even where `lo` has no MULTICAST flag (the Linux
//! default).

use std::net::{IpAddr, Ipv4Addr};

/// Highest domain id whose RTPS ports fit in 16 bits.
pub(crate) const MAX_DOMAIN_ID: u16 = 232;

/// How far discovery reaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// No discovery at all: the participant advertises no locator and announces to no
    /// one (ROS `OFF`).
    Off,
    /// This host only, over 127.0.0.1 (the `ins-health` default).
    Localhost,
    /// Every interface, multicast discovery on the subnet (ROS's default; also what
    /// `SYSTEM_DEFAULT` means here).
    Subnet,
}

impl DiscoveryRange {
    /// The ROS spelling.
    #[must_use]
    pub(crate) fn as_str(self) -> &'static str {
        match self {
            DiscoveryRange::Off => "OFF",
            DiscoveryRange::Localhost => "LOCALHOST",
            DiscoveryRange::Subnet => "SUBNET",
        }
    }
}

/// Errors in the discovery environment.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DiscoveryError {
    /// `ROS_DOMAIN_ID` is not an integer in range.
    #[error("ROS_DOMAIN_ID='{value}' is not an integer from 0 to {MAX_DOMAIN_ID}")]
    BadDomainId {
        /// The value.
        value: String,
    },
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE` is not a known value.
    #[error(
        "ROS_AUTOMATIC_DISCOVERY_RANGE='{value}' is not one of LOCALHOST, SUBNET, OFF, SYSTEM_DEFAULT"
    )]
    BadRange {
        /// The value.
        value: String,
    },
    /// `ROS_LOCALHOST_ONLY` is not 0 or 1.
    #[error("ROS_LOCALHOST_ONLY='{value}' is not 0 or 1")]
    BadLocalhostOnly {
        /// The value.
        value: String,
    },
}

/// Discovery settings of one participant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DiscoveryConfig {
    /// DDS domain.
    pub domain_id: u16,
    /// Range.
    pub range: DiscoveryRange,
    /// Where the range came from, for the log (e.g. `default`, `ROS_LOCALHOST_ONLY=1`).
    pub range_source: String,
    /// `ROS_STATIC_PEERS` entries (not supported: reported as a warning).
    pub static_peers: Vec<String>,
    /// Notes for the log (deprecated or ignored settings).
    pub warnings: Vec<String>,
}

impl Default for DiscoveryConfig {
    fn default() -> Self {
        DiscoveryConfig {
            domain_id: 0,
            range: DiscoveryRange::Localhost,
            range_source: "default".into(),
            static_peers: Vec::new(),
            warnings: Vec::new(),
        }
    }
}

impl DiscoveryConfig {
    /// Reads the process environment.
    ///
    /// # Errors
    /// As [`DiscoveryConfig::from_lookup`].
    pub(crate) fn from_env() -> Result<DiscoveryConfig, DiscoveryError> {
        Self::from_lookup(|k| std::env::var(k).ok())
    }

    /// Reads the settings through `get` (an environment lookup; empty values count as
    /// unset, like ROS does).
    ///
    /// # Errors
    /// [`DiscoveryError`] for a bad `ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE` or
    /// `ROS_LOCALHOST_ONLY`. Unlike ROS, which warns and falls back to its default, a bad
    /// value stops the node: the fallback would silently change the network exposure.
    pub(crate) fn from_lookup(
        get: impl Fn(&str) -> Option<String>,
    ) -> Result<DiscoveryConfig, DiscoveryError> {
        let var = |k: &str| {
            get(k)
                .map(|v| v.trim().to_owned())
                .filter(|v| !v.is_empty())
        };
        let mut cfg = DiscoveryConfig::default();
        if let Some(v) = var("ROS_DOMAIN_ID") {
            cfg.domain_id = v
                .parse::<u16>()
                .ok()
                .filter(|d| *d <= MAX_DOMAIN_ID)
                .ok_or(DiscoveryError::BadDomainId { value: v })?;
        }
        let range = match var("ROS_AUTOMATIC_DISCOVERY_RANGE") {
            None => None,
            Some(v) => Some(match v.to_ascii_uppercase().as_str() {
                "LOCALHOST" => DiscoveryRange::Localhost,
                "SUBNET" | "SYSTEM_DEFAULT" => DiscoveryRange::Subnet,
                "OFF" => DiscoveryRange::Off,
                _ => return Err(DiscoveryError::BadRange { value: v }),
            }),
        };
        let localhost_only = match var("ROS_LOCALHOST_ONLY").as_deref() {
            None | Some("0") => false,
            Some("1") => true,
            Some(other) => {
                return Err(DiscoveryError::BadLocalhostOnly {
                    value: other.to_owned(),
                });
            }
        };
        if localhost_only {
            cfg.range = DiscoveryRange::Localhost;
            cfg.range_source = "ROS_LOCALHOST_ONLY=1".into();
            cfg.warnings.push(
                "ROS_LOCALHOST_ONLY is deprecated; use ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"
                    .into(),
            );
            if let Some(r) = range
                && r != DiscoveryRange::Localhost
            {
                cfg.warnings.push(format!(
                    "ROS_LOCALHOST_ONLY=1 overrides ROS_AUTOMATIC_DISCOVERY_RANGE={}",
                    r.as_str()
                ));
            }
        } else if let Some(r) = range {
            cfg.range = r;
            cfg.range_source = "ROS_AUTOMATIC_DISCOVERY_RANGE".into();
        }
        if let Some(v) = var("ROS_STATIC_PEERS") {
            cfg.static_peers = v
                .split(';')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(str::to_owned)
                .collect();
            if !cfg.static_peers.is_empty() {
                cfg.warnings.push(format!(
                    "ROS_STATIC_PEERS ({}) is not supported by RustDDS and is ignored",
                    cfg.static_peers.join(";")
                ));
            }
        }
        Ok(cfg)
    }

    /// Interfaces the participant may use: `Some(vec![127.0.0.1])` for `LOCALHOST`,
    /// `Some(vec![])` for `OFF`, `None` (all) for `SUBNET`.
    #[must_use]
    pub fn only_networks(&self) -> Option<Vec<IpAddr>> {
        match self.range {
            DiscoveryRange::Off => Some(Vec::new()),
            DiscoveryRange::Localhost => Some(vec![IpAddr::V4(Ipv4Addr::LOCALHOST)]),
            DiscoveryRange::Subnet => None,
        }
    }

    /// Whether same-host SPDP over 127.0.0.1 is on (every range but `OFF`).
    #[must_use]
    pub(crate) fn same_host_loopback(&self) -> bool {
        self.range != DiscoveryRange::Off
    }

    /// A RustDDS participant builder with these settings.
    #[must_use]
    pub fn participant_builder(&self) -> rustdds::DomainParticipantBuilder {
        let b = rustdds::DomainParticipantBuilder::new(self.domain_id)
            .same_host_loopback(self.same_host_loopback());
        match self.only_networks() {
            Some(nets) => b.with_only_networks(nets),
            None => b,
        }
    }

    /// One line for the log.
    #[must_use]
    pub(crate) fn describe(&self) -> String {
        format!(
            "ROS_DOMAIN_ID={} discovery range {} ({})",
            self.domain_id,
            self.range.as_str(),
            self.range_source
        )
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    fn cfg(vars: &[(&str, &str)]) -> Result<DiscoveryConfig, DiscoveryError> {
        let map: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
            .collect();
        DiscoveryConfig::from_lookup(|k| map.get(k).cloned())
    }

    #[test]
    fn default_is_localhost_domain_0() -> Result<(), DiscoveryError> {
        let c = cfg(&[])?;
        assert_eq!(c.domain_id, 0);
        assert_eq!(c.range, DiscoveryRange::Localhost);
        assert_eq!(
            c.only_networks(),
            Some(vec![IpAddr::V4(Ipv4Addr::LOCALHOST)])
        );
        assert!(c.same_host_loopback());
        // Empty values are unset.
        let c = cfg(&[
            ("ROS_DOMAIN_ID", ""),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", " "),
        ])?;
        assert_eq!((c.domain_id, c.range), (0, DiscoveryRange::Localhost));
        Ok(())
    }

    #[test]
    fn ranges() -> Result<(), DiscoveryError> {
        let r = |v: &str| cfg(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", v)]).map(|c| c.range);
        assert_eq!(r("LOCALHOST")?, DiscoveryRange::Localhost);
        assert_eq!(r("subnet")?, DiscoveryRange::Subnet);
        assert_eq!(r("SYSTEM_DEFAULT")?, DiscoveryRange::Subnet);
        assert_eq!(r("OFF")?, DiscoveryRange::Off);
        assert!(matches!(r("LAN"), Err(DiscoveryError::BadRange { .. })));
        let off = cfg(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")])?;
        assert_eq!(off.only_networks(), Some(vec![]));
        assert!(!off.same_host_loopback());
        let subnet = cfg(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")])?;
        assert_eq!(subnet.only_networks(), None);
        Ok(())
    }

    #[test]
    fn localhost_only_wins() -> Result<(), DiscoveryError> {
        let c = cfg(&[
            ("ROS_LOCALHOST_ONLY", "1"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"),
        ])?;
        assert_eq!(c.range, DiscoveryRange::Localhost);
        assert_eq!(c.warnings.len(), 2);
        let c = cfg(&[
            ("ROS_LOCALHOST_ONLY", "0"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"),
        ])?;
        assert_eq!(c.range, DiscoveryRange::Subnet);
        assert!(matches!(
            cfg(&[("ROS_LOCALHOST_ONLY", "yes")]),
            Err(DiscoveryError::BadLocalhostOnly { .. })
        ));
        Ok(())
    }

    #[test]
    fn domain_ids() -> Result<(), DiscoveryError> {
        assert_eq!(cfg(&[("ROS_DOMAIN_ID", "42")])?.domain_id, 42);
        assert_eq!(cfg(&[("ROS_DOMAIN_ID", "232")])?.domain_id, 232);
        for bad in ["233", "-1", "x", "70000"] {
            assert!(matches!(
                cfg(&[("ROS_DOMAIN_ID", bad)]),
                Err(DiscoveryError::BadDomainId { .. })
            ));
        }
        Ok(())
    }

    #[test]
    fn static_peers_warn() -> Result<(), DiscoveryError> {
        let c = cfg(&[("ROS_STATIC_PEERS", "10.0.0.2; host-b;")])?;
        assert_eq!(c.static_peers, ["10.0.0.2", "host-b"]);
        assert_eq!(c.warnings.len(), 1);
        assert_eq!(c.range, DiscoveryRange::Localhost);
        Ok(())
    }
}
