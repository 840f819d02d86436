//! `index.html`: the figures, the final identified values and the level changes, with
//! exact values in `data-*` attributes for tests and tools.

use std::fmt::Write as _;

use super::data::Data;
use super::figures::Fig;
use super::{AXES, SIZE};
use crate::estimation::health::Level;
use crate::estimation::units::DEG_PER_HOUR;
use crate::io::msgs::{InputCount, InputCounters};

pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A span with the exact value in `data-value` and a rounded one shown.
pub(super) fn span(key: &str, v: f64, shown: &str) -> String {
    format!(
        "<span data-key=\"{key}\" data-value=\"{v:e}\">{}</span>",
        esc(shown)
    )
}

/// A table cell with the exact value in `data-value` and a rounded one shown.
pub(crate) fn cell(key: &str, v: f64, shown: &str) -> String {
    format!(
        "<td data-key=\"{key}\" data-value=\"{v:e}\">{}</td>",
        esc(shown)
    )
}

/// A page's head, style and title line (both models' reports, the ledger's plot).
pub(crate) fn head(title: &str) -> String {
    let t = esc(title);
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n\
         <title>{t}</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 1.5em; max-width: 1450px; }}\n\
         table {{ border-collapse: collapse; margin: 1em 0; }}\n\
         td, th {{ border: 1px solid #bbb; padding: 0.3em 0.6em; text-align: right; }}\n\
         th {{ background: #eee; }}\n img {{ max-width: 100%; border: 1px solid #ddd; }}\n\
         figure {{ margin: 1.5em 0; }}\n .note {{ color: #a00; }}\n\
         </style>\n</head>\n<body>\n<h1>{t}</h1>\n"
    )
}

/// The page's end. The browser check reads the title: every image must have loaded.
pub(crate) const SCRIPT: &str = "<script>\nwindow.addEventListener('load', function () {\n\
         var imgs = Array.prototype.slice.call(document.images);\n\
         var bad = imgs.filter(function (i) { return !i.complete || i.naturalWidth === 0; });\n\
         document.title = bad.length === 0 ? 'report-ok ' + imgs.length + ' images'\n\
           : 'report-broken ' + bad.map(function (i) { return i.getAttribute('src'); }).join(' ');\n\
         });\n</script>\n</body>\n</html>\n";

/// The input-samples table of `rows` (name, counts), then the resets and gaps.
pub(super) fn inputs_table(h: &mut String, i: &InputCounters, rows: &[(&str, &InputCount)]) {
    h.push_str("<h2>Input samples</h2>\n<table id=\"inputs\">\n<tr><th>input</th><th>accepted</th><th>rejected</th>\
        <th>non-finite</th><th>duplicate</th><th>backwards</th><th>out of buffer</th><th>INS gap</th>\
        <th>outlier</th><th>overflow</th><th>decode error</th></tr>\n");
    for &(name, n) in rows {
        let rejected = n.non_finite
            + n.duplicate
            + n.backwards
            + n.out_of_buffer
            + n.ins_gap
            + n.outlier
            + n.overflow
            + n.decode_error;
        let _ = write!(h, "<tr data-input=\"{name}\"><td>{name}</td>");
        for (k, v) in [
            ("accepted", n.accepted),
            ("rejected", rejected),
            ("non_finite", n.non_finite),
            ("duplicate", n.duplicate),
            ("backwards", n.backwards),
            ("out_of_buffer", n.out_of_buffer),
            ("ins_gap", n.ins_gap),
            ("outlier", n.outlier),
            ("overflow", n.overflow),
            ("decode_error", n.decode_error),
        ] {
            let _ = write!(h, "<td data-key=\"{k}\" data-value=\"{v}\">{v}</td>");
        }
        h.push_str("</tr>\n");
    }
    let _ = writeln!(
        h,
        "</table>\n<p>Filter resets: {}, INS gaps: {}.</p>",
        i.resets, i.gaps
    );
}

pub(super) fn index_html(d: &Data, title: &str) -> String {
    let mut h = head("ins-health report");
    let _ = writeln!(
        h,
        "<p>Results bag: <code>{}</code>; \
         {} state messages over {:.2} h, {} plain nominal filter messages, {} truth messages.</p>",
        esc(title),
        d.t.len(),
        d.t.last().copied().unwrap_or(0.0) / 3600.0,
        d.nominal_count,
        d.truth_count
    );
    if !d.has_nominal() {
        h.push_str("<p class=\"note\">No /ins_health/nominal topic: replay with <code>--with-nominal</code> to compare with the plain nominal filter.</p>\n");
    }
    if !d.has_truth() {
        h.push_str("<p class=\"note\">No /sim/truth topic: the estimation error cannot be drawn; the error figures show the normalised innovations instead.</p>\n");
    }
    h.push_str("<h2>Final identified values</h2>\n<table id=\"summary\">\n<tr><th>channel</th><th>level</th>\
        <th>sigma_w (deg/h)</th><th>95 % interval (deg/h)</th><th>tau_w (s)</th><th>95 % interval (s)</th>\
        <th>nominal sigma_w (deg/h)</th><th>nominal tau_w (s)</th><th>GLR</th><th>block NIS</th>\
        <th>flags</th><th>message</th></tr>\n");
    for c in &d.last.channels {
        let dh = |v: f64| v / DEG_PER_HOUR;
        let _ = writeln!(
            h,
            "<tr data-axis=\"{}\"><td>{}</td><td data-key=\"level\" data-value=\"{}\">{}</td>{}<td>{} .. {}</td>{}<td>{} .. {}</td>{}{}{}{}<td>{}</td><td style=\"text-align:left\">{}</td></tr>",
            esc(&c.axis),
            esc(&c.axis),
            c.level,
            Level::from_u8(c.level).map_or("?", Level::name),
            cell(
                "sigma_w_deg_h",
                dh(c.sigma_w),
                &format!("{:.4}", dh(c.sigma_w))
            ),
            span(
                "sigma_w_lo_deg_h",
                dh(c.sigma_w_lo),
                &format!("{:.4}", dh(c.sigma_w_lo))
            ),
            span(
                "sigma_w_hi_deg_h",
                dh(c.sigma_w_hi),
                &format!("{:.4}", dh(c.sigma_w_hi))
            ),
            cell("tau_w_s", c.tau_w, &format!("{:.0}", c.tau_w)),
            span("tau_w_lo_s", c.tau_w_lo, &format!("{:.0}", c.tau_w_lo)),
            span("tau_w_hi_s", c.tau_w_hi, &format!("{:.0}", c.tau_w_hi)),
            cell(
                "sigma_w_nominal_deg_h",
                dh(c.sigma_w_nominal),
                &format!("{:.4}", dh(c.sigma_w_nominal))
            ),
            cell(
                "tau_w_nominal_s",
                c.tau_w_nominal,
                &format!("{:.0}", c.tau_w_nominal)
            ),
            cell("glr", c.glr, &format!("{:.1}", c.glr)),
            cell("nis_block", c.nis_block, &format!("{:.2}", c.nis_block)),
            esc(&c.flag_names().join(", ")),
            esc(&c.message),
        );
    }
    h.push_str("</table>\n");
    let i = &d.last.inputs;
    inputs_table(&mut h, i, &[("ins", &i.ins), ("aid", &i.aid)]);
    for (k, axis) in AXES.iter().enumerate() {
        let _ = writeln!(h, "<h2>{axis} channel</h2>");
        for fig in Fig::ALL {
            let stem = fig.stem(k);
            let _ = writeln!(
                h,
                "<figure><a href=\"{stem}.svg\"><img src=\"{stem}.png\" alt=\"{stem}\" width=\"{}\" height=\"{}\"/></a>\
                 <figcaption>{} (<a href=\"{stem}.svg\">SVG</a>)</figcaption></figure>",
                SIZE.0,
                SIZE.1,
                esc(&fig.caption(d, k))
            );
        }
    }
    h.push_str(SCRIPT);
    h
}
