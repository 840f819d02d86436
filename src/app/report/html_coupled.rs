//! `index.html` of a coupled-model bag: what the bag lacks, the final estimates of the
//! coupled state, the health statistics, the input counts (INS, aid, IMU, position) and
//! the figures, with exact values in `data-*` attributes for tests and tools.

use std::fmt::Write as _;

use super::ARCSEC_PER_RAD;
use super::coupled::{CoupledReport, GYRO_BIAS};
use super::data::{COUPLED_LEN, Data};
use super::html::{SCRIPT, cell, esc, head, inputs_table, span};
use crate::estimation::health::Level;
use crate::estimation::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};

/// Name, drawn unit and drawn unit per SI unit of each published entry, in the order of
/// `coupled_state` (InsHealth.msg).
const ENTRIES: [(&str, &str, f64); COUPLED_LEN] = [
    ("velocity error east dV_E", "m/s", 1.0),
    ("velocity error north dV_N", "m/s", 1.0),
    ("tilt east phi_E", "arcsec", ARCSEC_PER_RAD),
    ("tilt north phi_N", "arcsec", ARCSEC_PER_RAD),
    ("azimuth phi_U", "mrad", 1.0 / MILLIRAD),
    ("latitude error dL", "arcsec", ARCSEC_PER_RAD),
    ("accelerometer error x", "mg", 1.0 / MILLI_G),
    ("accelerometer error y", "mg", 1.0 / MILLI_G),
    ("accelerometer error z", "mg", 1.0 / MILLI_G),
    ("gyro drift x", "deg/h", 1.0 / DEG_PER_HOUR),
    ("gyro drift y", "deg/h", 1.0 / DEG_PER_HOUR),
    ("gyro drift z", "deg/h", 1.0 / DEG_PER_HOUR),
    ("aid latency error", "ms", 1e3),
];

/// Name, unit and scale of entry `i`, the appended turn-on biases included.
fn entry(i: usize) -> (String, &'static str, f64) {
    const AXIS: [&str; 3] = ["x", "y", "z"];
    if let Some(&(n, u, s)) = ENTRIES.get(i) {
        (n.to_string(), u, s)
    } else if (GYRO_BIAS..GYRO_BIAS + 3).contains(&i) {
        (
            format!("gyro turn-on bias {}", AXIS[i - GYRO_BIAS]),
            "deg/h",
            1.0 / DEG_PER_HOUR,
        )
    } else {
        (format!("entry {i}"), "SI", 1.0)
    }
}

fn sig(v: f64) -> String {
    format!("{v:.4}")
}

pub(super) fn index_html(d: &Data, r: &CoupledReport, title: &str) -> String {
    let mut h = head("ins-health report");
    let l = &d.last;
    let _ = writeln!(
        h,
        "<p>Results bag: <code>{}</code>; error model <b data-key=\"error_model\">coupled</b> \
         (the navigation-frame error model of a strapdown INS); {} state messages over {:.2} h, \
         {} plain nominal filter messages, {} truth messages. Attitude from {}; latitude and \
         height from {}.</p>",
        esc(title),
        d.t.len(),
        d.t.last().copied().unwrap_or(0.0) / 3600.0,
        d.nominal_count,
        d.truth_count,
        if l.attitude_from_imu {
            "the INS's IMU"
        } else {
            "the flight path (no IMU input)"
        },
        if l.position_from_ins {
            "the INS"
        } else {
            "the site parameters (no INS position)"
        },
    );
    if !r.lacks.is_empty() {
        h.push_str("<h2>What the bag lacks</h2>\n<ul id=\"lacks\">\n");
        for (key, line) in &r.lacks {
            let _ = writeln!(
                h,
                "<li class=\"note\" data-lacks=\"{key}\">{}</li>",
                esc(line)
            );
        }
        h.push_str("</ul>\n");
    }

    // Final estimates of the coupled state.
    h.push_str(
        "<h2>Final estimates</h2>\n<table id=\"coupled\">\n<tr><th>state</th><th>estimate</th>\
         <th>1 sigma</th><th>unit</th></tr>\n",
    );
    for (i, x) in l.coupled_state.iter().enumerate() {
        let (name, unit, s) = entry(i);
        let sd = l.coupled_sigma.get(i).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            h,
            "<tr data-index=\"{i}\"><td style=\"text-align:left\">{}</td>{}{}<td>{unit}</td></tr>",
            esc(&name),
            cell("estimate", *x, &sig(x * s)),
            cell("sigma", sd, &sig(sd * s)),
        );
    }
    h.push_str("</table>\n");
    let ms = |v: f64| format!("{:.2}", v * 1e3);
    let _ = writeln!(
        h,
        "<table id=\"latency\">\n<tr><th>aid latency</th><th>compensated (ms)</th>\
         <th>identified (ms)</th><th>95 % interval (ms)</th></tr>\n<tr><td>aid</td>{}{}<td>{} .. {}</td></tr>\n</table>",
        cell(
            "aid_latency_compensated_s",
            l.aid_latency_compensated,
            &ms(l.aid_latency_compensated)
        ),
        cell("aid_latency_s", l.aid_latency, &ms(l.aid_latency)),
        span("aid_latency_lo_s", l.aid_latency_lo, &ms(l.aid_latency_lo)),
        span("aid_latency_hi_s", l.aid_latency_hi, &ms(l.aid_latency_hi)),
    );

    // The drift model (one per channel in the message; the coupled bank shares it).
    h.push_str(
        "<h2>Identified gyro-drift model</h2>\n<table id=\"model\">\n<tr><th>channel</th>\
         <th>sigma_w (deg/h)</th><th>95 % interval (deg/h)</th><th>tau_w (s)</th>\
         <th>95 % interval (s)</th><th>q_w (rad^2/s^3)</th><th>95 % interval (rad^2/s^3)</th>\
         <th>nominal sigma_w (deg/h)</th><th>nominal tau_w (s)</th></tr>\n",
    );
    for c in &l.channels {
        let dh = |v: f64| v / DEG_PER_HOUR;
        let _ = writeln!(
            h,
            "<tr data-axis=\"{}\"><td>{}</td>{}<td>{} .. {}</td>{}<td>{} .. {}</td>{}<td>{} .. {}</td>{}{}</tr>",
            esc(&c.axis),
            esc(&c.axis),
            cell("sigma_w_deg_h", dh(c.sigma_w), &sig(dh(c.sigma_w))),
            span("sigma_w_lo_deg_h", dh(c.sigma_w_lo), &sig(dh(c.sigma_w_lo))),
            span("sigma_w_hi_deg_h", dh(c.sigma_w_hi), &sig(dh(c.sigma_w_hi))),
            cell("tau_w_s", c.tau_w, &format!("{:.0}", c.tau_w)),
            span("tau_w_lo_s", c.tau_w_lo, &format!("{:.0}", c.tau_w_lo)),
            span("tau_w_hi_s", c.tau_w_hi, &format!("{:.0}", c.tau_w_hi)),
            cell("q_w", c.q_w, &format!("{:.3e}", c.q_w)),
            span("q_w_lo", c.q_w_lo, &format!("{:.3e}", c.q_w_lo)),
            span("q_w_hi", c.q_w_hi, &format!("{:.3e}", c.q_w_hi)),
            cell(
                "sigma_w_nominal_deg_h",
                dh(c.sigma_w_nominal),
                &sig(dh(c.sigma_w_nominal))
            ),
            cell(
                "tau_w_nominal_s",
                c.tau_w_nominal,
                &format!("{:.0}", c.tau_w_nominal)
            ),
        );
    }
    h.push_str("</table>\n");

    // Health: levels and statistics per channel.
    let _ = writeln!(
        h,
        "<h2>Health</h2>\n<p>Overall level: <span data-key=\"overall_level\" data-value=\"{}\">{}</span>; {}</p>",
        l.level,
        Level::from_u8(l.level).map_or("?", Level::name),
        esc(&l.message)
    );
    h.push_str(
        "<table id=\"summary\">\n<tr><th>channel</th><th>level</th><th>GLR</th><th>GLR threshold</th>\
         <th>block NIS</th><th>NIS threshold</th><th>edge statistic</th><th>edge threshold</th>\
         <th>flags</th><th>message</th></tr>\n",
    );
    for (k, c) in l.channels.iter().enumerate() {
        let edge = l.edge_statistic.get(k).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            h,
            "<tr data-axis=\"{}\"><td>{}</td><td data-key=\"level\" data-value=\"{}\">{}</td>{}{}{}{}{}{}<td>{}</td><td style=\"text-align:left\">{}</td></tr>",
            esc(&c.axis),
            esc(&c.axis),
            c.level,
            Level::from_u8(c.level).map_or("?", Level::name),
            cell("glr", c.glr, &format!("{:.1}", c.glr)),
            cell(
                "glr_threshold",
                c.glr_threshold,
                &format!("{:.1}", c.glr_threshold)
            ),
            cell("nis_block", c.nis_block, &format!("{:.2}", c.nis_block)),
            cell(
                "nis_threshold",
                c.nis_threshold,
                &format!("{:.2}", c.nis_threshold)
            ),
            cell("edge_statistic", edge, &format!("{edge:.2}")),
            cell(
                "edge_threshold",
                l.edge_threshold,
                &format!("{:.2}", l.edge_threshold)
            ),
            esc(&c.flag_names().join(", ")),
            esc(&c.message),
        );
    }
    h.push_str("</table>\n");

    let i = &l.inputs;
    inputs_table(
        &mut h,
        i,
        &[
            ("ins", &i.ins),
            ("aid", &i.aid),
            ("imu", &i.imu),
            ("position", &i.position),
        ],
    );

    for f in &r.figures {
        let (w, ht) = f.size();
        let stem = f.stem;
        let _ = writeln!(
            h,
            "<h2>{}</h2>\n<figure data-figure=\"{stem}\"><a href=\"{stem}.svg\"><img src=\"{stem}.png\" alt=\"{stem}\" width=\"{w}\" height=\"{ht}\"/></a>\
             <figcaption>{}. Panels: <span class=\"panels\">{}</span> (<a href=\"{stem}.svg\">SVG</a>)</figcaption></figure>",
            esc(&heading(stem)),
            esc(&f.caption),
            esc(&f.panel_titles().join("; ")),
        );
    }
    h.push_str(SCRIPT);
    h
}

/// A figure's heading: its stem with a capital.
fn heading(stem: &str) -> String {
    let mut c = stem.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}
