#!/usr/bin/env python3
"""Check one scrape of the node's /metrics against the contract of docs/metrics.md.

Usage:
  metrics_check.py --url http://127.0.0.1:9464/metrics [--no-ledger] [--paper]
  metrics_check.py --openmetrics FILE --text FILE [--no-ledger] [--paper]
  metrics_check.py --contract docs/metrics.md        (alone, or with either of the above)

--url fetches the endpoint twice: asking for OpenMetrics 1.0 (as Prometheus does) and
with no Accept header (the Prometheus text format 0.0.4). The first is parsed with
prometheus_client's OpenMetrics parser, the second with its 0.0.4 parser (an
independent reading of what the node writes). Both must hold every metric of CONTRACT
below with its type and exactly its labels (hardware_id on all; channel = east and
north on per-channel ones), the latency histogram its buckets 25 us .. 250 ms and +Inf
with monotone counts, every counter >= 0, no value NaN.

--no-ledger: the node runs without a ledger, so the ledger's ins_health_unit_* series
must be absent; --paper: the paper's error model, so the coupled model's series must be
absent (docs/metrics.md: left out rather than sent as NaN).

--contract checks that CONTRACT and the table of docs/metrics.md name the same metrics
with the same types and labels, so the two cannot drift apart.

Talks to no host but --url's (proxies from the environment are ignored). Needs
prometheus-client (tests/python/requirements.txt).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import urllib.request
from pathlib import Path

from prometheus_client.openmetrics.parser import text_string_to_metric_families as parse_openmetrics
from prometheus_client.parser import text_string_to_metric_families as parse_text

# name, type, labels besides hardware_id, group. 'info' means an OpenMetrics info (or a
# gauge: the 0.0.4 format has no info type). group: core (always sent), ledger (only
# with a ledger), coupled (only under the coupled model).
CONTRACT: list[tuple[str, str, tuple[str, ...], str]] = [
    ('ins_health_build_info', 'info', ('version', 'error_model'), 'core'),
    ('ins_health_states_total', 'counter', (), 'core'),
    ('ins_health_state_timestamp_seconds', 'gauge', (), 'core'),
    ('ins_health_unit_level', 'gauge', (), 'core'),
    ('ins_health_level', 'gauge', ('channel',), 'core'),
    ('ins_health_level_changes_total', 'counter', ('channel', 'to'), 'core'),
    ('ins_health_flag', 'gauge', ('channel', 'flag'), 'core'),
    ('ins_health_glr', 'gauge', ('channel',), 'core'),
    ('ins_health_glr_threshold', 'gauge', ('channel',), 'core'),
    ('ins_health_nis_block', 'gauge', ('channel',), 'core'),
    ('ins_health_nis_threshold', 'gauge', ('channel',), 'core'),
    ('ins_health_edge_statistic', 'gauge', ('channel',), 'core'),
    ('ins_health_edge_threshold', 'gauge', ('channel',), 'core'),
    ('ins_health_tau_w_seconds', 'gauge', ('channel',), 'core'),
    ('ins_health_tau_w_lower_seconds', 'gauge', ('channel',), 'core'),
    ('ins_health_tau_w_upper_seconds', 'gauge', ('channel',), 'core'),
    ('ins_health_sigma_w_radians_per_second', 'gauge', ('channel',), 'core'),
    ('ins_health_sigma_w_lower_radians_per_second', 'gauge', ('channel',), 'core'),
    ('ins_health_sigma_w_upper_radians_per_second', 'gauge', ('channel',), 'core'),
    ('ins_health_q_w_radians_squared_per_second_cubed', 'gauge', ('channel',), 'core'),
    ('ins_health_q_w_lower_radians_squared_per_second_cubed', 'gauge', ('channel',), 'core'),
    ('ins_health_q_w_upper_radians_squared_per_second_cubed', 'gauge', ('channel',), 'core'),
    ('ins_health_innovation_meters_per_second', 'gauge', ('channel',), 'core'),
    ('ins_health_innovation_sigma_meters_per_second', 'gauge', ('channel',), 'core'),
    ('ins_health_azimuth_error_radians', 'gauge', (), 'coupled'),
    ('ins_health_azimuth_error_sigma_radians', 'gauge', (), 'coupled'),
    ('ins_health_aid_latency_seconds', 'gauge', (), 'coupled'),
    ('ins_health_aid_latency_lower_seconds', 'gauge', (), 'coupled'),
    ('ins_health_aid_latency_upper_seconds', 'gauge', (), 'coupled'),
    ('ins_health_inputs_accepted_total', 'counter', ('source',), 'core'),
    ('ins_health_inputs_rejected_total', 'counter', ('source', 'reason'), 'core'),
    ('ins_health_estimator_resets_total', 'counter', (), 'core'),
    ('ins_health_aid_gaps_total', 'counter', (), 'core'),
    ('ins_health_processing_latency_seconds', 'histogram', (), 'core'),
    ('ins_health_unit_flights', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_hours', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_tau_w_seconds', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_tau_w_lower_seconds', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_tau_w_upper_seconds', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_sigma_w_radians_per_second', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_sigma_w_lower_radians_per_second', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_sigma_w_upper_radians_per_second', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_q_w_radians_squared_per_second_cubed', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_q_w_lower_radians_squared_per_second_cubed', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_q_w_upper_radians_squared_per_second_cubed', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_trend_statistic', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_trend_threshold', 'gauge', ('channel',), 'ledger'),
    ('ins_health_unit_drift_model_changed', 'gauge', ('channel',), 'ledger'),
]

CHANNELS = {'east', 'north'}
# The values an enumerated label may take (docs/metrics.md).
LABEL_VALUES = {
    'channel': CHANNELS,
    'to': {'OK', 'WARN', 'ERROR', 'STALE'},
    'flag': {'model_mismatch', 'output_inconsistent', 'param_at_edge', 'stale'},
    'source': {'ins', 'aid', 'imu', 'position'},
    'reason': {'non_finite', 'duplicate', 'backwards', 'out_of_buffer', 'ins_gap', 'outlier',
               'overflow', 'decode_error'},
    'error_model': {'paper', 'coupled'},
}
# Gauges whose value is one of a few codes.
VALUE_SETS = {
    'ins_health_build_info': {1.0},
    'ins_health_unit_level': {0.0, 1.0, 2.0, 3.0},
    'ins_health_level': {0.0, 1.0, 2.0, 3.0},
    'ins_health_flag': {0.0, 1.0},
    'ins_health_unit_drift_model_changed': {0.0, 1.0},
}
HISTOGRAM = 'ins_health_processing_latency_seconds'
# 25 us .. 250 ms; the steps between are the node's, only the ends are the contract's.
FIRST_BUCKET, LAST_BUCKET = 25e-6, 0.25

OPENMETRICS_ACCEPT = 'application/openmetrics-text; version=1.0.0'


class Failures:
    def __init__(self):
        self.items: list[str] = []

    def __call__(self, msg: str) -> None:
        self.items.append(msg)


# --- reading a scrape ----------------------------------------------------------------

def fetch(url: str, accept: str | None) -> tuple[str, str]:
    """(body, Content-Type) of one GET of url, never through a proxy."""
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    req = urllib.request.Request(url, headers={'Accept': accept} if accept else {})
    with opener.open(req, timeout=10) as r:
        return r.read().decode('utf-8'), r.headers.get('Content-Type', '')


def contract_name(family) -> str:
    """The contract's name of a parsed family (the parsers strip _total and _info)."""
    if family.type == 'counter' and not family.name.endswith('_total'):
        return family.name + '_total'
    if family.type == 'info' and not family.name.endswith('_info'):
        return family.name + '_info'
    return family.name


def series_of(families) -> dict[str, tuple[str, list]]:
    """contract name -> (type, samples), families without samples left out (as absent)."""
    out = {}
    for f in families:
        samples = [s for s in f.samples if not s.name.endswith('_created')]
        if samples:
            out[contract_name(f)] = (f.type, samples)
    return out


# --- the checks ----------------------------------------------------------------------

def check_scrape(fmt: str, got: dict, args, fail: Failures) -> set:
    """Checks one parsed scrape; returns its series keys (name + labels) for comparing
    the two formats."""
    expected = {n: (t, labels, g) for n, t, labels, g in CONTRACT}
    absent_groups = ({'ledger'} if args.no_ledger else set()) | ({'coupled'} if args.paper else set())
    keys = set()
    hardware_ids = set()
    for name, (typ, labels, group) in expected.items():
        if group in absent_groups:
            if name in got:
                fail(f'{fmt}: {name} sent, but the {group} values must be left out here')
            continue
        if name not in got:
            if name not in args.allow_missing:
                fail(f'{fmt}: {name} missing')
            continue
        ftype, samples = got[name]
        ok_types = {'info', 'gauge'} if typ == 'info' else {typ}
        if ftype not in ok_types:
            # "unknown": no # TYPE line names these samples (in 0.0.4 a counter's TYPE
            # names the _total series, and there is no info type: a gauge)
            fail(f'{fmt}: {name} is {ftype}, not {typ}'
                 + (' (its # TYPE line does not name it)' if ftype == 'unknown' else ''))
        want = {'hardware_id', *labels}
        channels = set()
        for s in samples:
            have = set(s.labels) - ({'le'} if s.name.endswith('_bucket') else set())
            if have != want:
                fail(f'{fmt}: {s.name}{s.labels}: labels {sorted(have)}, not {sorted(want)}')
                continue
            hardware_ids.add(s.labels['hardware_id'])
            for label in labels:
                allowed = LABEL_VALUES.get(label)
                if allowed and s.labels[label] not in allowed:
                    fail(f'{fmt}: {s.name}: {label}="{s.labels[label]}" is not one of {sorted(allowed)}')
            channels.add(s.labels.get('channel'))
            v = s.value
            if math.isnan(v):
                fail(f'{fmt}: {s.name}{s.labels} is NaN (a missing value is left out)')
            if typ in ('counter', 'histogram') and not v >= 0:
                fail(f'{fmt}: {s.name}{s.labels} = {v} < 0')
            if name in VALUE_SETS and v not in VALUE_SETS[name]:
                fail(f'{fmt}: {s.name}{s.labels} = {v}, not one of {sorted(VALUE_SETS[name])}')
            # A bucket's bound is a number: OpenMetrics writes 0.000025, 0.0.4 2.5e-05.
            labels = {k: (repr(float(v)) if k == 'le' else v) for k, v in s.labels.items()}
            keys.add((s.name, tuple(sorted(labels.items()))))
        if 'channel' in labels and channels != CHANNELS:
            fail(f'{fmt}: {name}: channels {sorted(c for c in channels if c)}, not {sorted(CHANNELS)}')
        if name == 'ins_health_flag':
            pairs = {(s.labels.get('channel'), s.labels.get('flag')) for s in samples}
            missing = {(c, f) for c in CHANNELS for f in LABEL_VALUES['flag']} - pairs
            if missing:
                fail(f'{fmt}: ins_health_flag lacks {sorted(missing)} (a 0/1 gauge is always sent)')
        if name == HISTOGRAM:
            check_histogram(fmt, samples, fail)
    unknown = sorted(set(got) - set(expected))
    if unknown:
        fail(f'{fmt}: metrics not in the contract: {unknown}')
    if len(hardware_ids) > 1:
        fail(f'{fmt}: more than one hardware_id: {sorted(hardware_ids)}')
    if args.hardware_id and hardware_ids and hardware_ids != {args.hardware_id}:
        fail(f'{fmt}: hardware_id {sorted(hardware_ids)}, not {args.hardware_id}')
    return keys


def check_histogram(fmt: str, samples, fail: Failures) -> None:
    buckets = [(float(s.labels['le']), s.value) for s in samples if s.name == HISTOGRAM + '_bucket']
    count = [s.value for s in samples if s.name == HISTOGRAM + '_count']
    total = [s.value for s in samples if s.name == HISTOGRAM + '_sum']
    bounds = [b for b, _ in buckets]
    if bounds != sorted(bounds) or len(set(bounds)) != len(bounds):
        fail(f'{fmt}: {HISTOGRAM} buckets not in increasing order: {bounds}')
    bounds = sorted(set(bounds))
    finite = [b for b in bounds if math.isfinite(b)]
    if not bounds or bounds[-1] != math.inf:
        fail(f'{fmt}: {HISTOGRAM} has no +Inf bucket')
    if not finite or not (math.isclose(finite[0], FIRST_BUCKET) and math.isclose(finite[-1], LAST_BUCKET)):
        fail(f'{fmt}: {HISTOGRAM} buckets {finite}: not {FIRST_BUCKET} .. {LAST_BUCKET}')
    counts = [c for _, c in sorted(buckets)]
    if any(b < a for a, b in zip(counts, counts[1:])):
        fail(f'{fmt}: {HISTOGRAM} bucket counts not monotone: {counts}')
    if len(count) != 1 or len(total) != 1:
        fail(f'{fmt}: {HISTOGRAM} needs one _count and one _sum')
    elif counts and counts[-1] != count[0]:
        fail(f'{fmt}: {HISTOGRAM} +Inf bucket {counts[-1]} != _count {count[0]}')


# --- docs/metrics.md's table ---------------------------------------------------------

def contract_from_doc(path: Path) -> dict[str, tuple[str, tuple[str, ...]]]:
    """name -> (type, labels) from the metrics table of docs/metrics.md, its
    abbreviations expanded: `..._upper_...` (the previous name with upper for lower),
    `ins_health_q_w_lower_...` (the row above's name with lower_ after the stem), and
    `(+ bounds)` / (+ `_lower_`, `_upper_`) (lower_ and upper_ after the `_w_` stem)."""
    out: dict[str, tuple[str, tuple[str, ...]]] = {}
    previous = ''
    for line in path.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if len(cells) != 4 or not cells[0].startswith('`ins_health_'):
            continue
        first, typ, labels_cell, _ = cells
        typ = 'info' if 'info' in typ else typ.split()[0]
        labels = tuple(re.findall(r'`(\w+)`', labels_cell))
        names: list[str] = []
        for tok in re.findall(r'`([^`]+)`', first):
            if tok.startswith('_'):
                continue  # the _lower_/_upper_ of "(+ `_lower_`, `_upper_`)"
            if tok.startswith('...'):
                # `..._upper_...`: the name before with _upper_ for _lower_
                word = tok.strip('.').strip('_')
                names.append(re.sub(r'_lower_', f'_{word}_', names[-1], count=1))
            elif tok.endswith('...'):
                # `ins_health_q_w_lower_...`: stem + lower_ + the row above's rest
                stem, word = re.match(r'(.*_)(\w+?)_\.\.\.$', tok).groups()
                if not previous.startswith(stem):
                    raise ValueError(f'{path}: cannot expand {tok} after {previous}')
                names.append(stem + word + '_' + previous[len(stem):])
            else:
                names.append(tok)
        if '(+' in first:
            base = names[0]
            m = re.match(r'(.*?_w_)(.*)', base)
            if not m:
                raise ValueError(f'{path}: cannot expand the bounds of {base}')
            names += [m.group(1) + 'lower_' + m.group(2), m.group(1) + 'upper_' + m.group(2)]
        for n in names:
            out[n] = (typ, labels)
        previous = names[0]
    return out


def check_contract(path: Path, fail: Failures) -> int:
    doc = contract_from_doc(path)
    ours = {n: (t, labels) for n, t, labels, _ in CONTRACT}
    for n in sorted(set(doc) - set(ours)):
        fail(f'{path}: {n} is not in CONTRACT of {Path(__file__).name}')
    for n in sorted(set(ours) - set(doc)):
        fail(f'{path}: lacks {n} of CONTRACT')
    for n in sorted(set(doc) & set(ours)):
        if doc[n] != ours[n]:
            fail(f'{path}: {n} is {doc[n]}, CONTRACT says {ours[n]}')
    return len(doc)


# --- main ----------------------------------------------------------------------------

def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--url', help="the node's /metrics URL")
    ap.add_argument('--openmetrics', type=Path, help='a saved OpenMetrics scrape')
    ap.add_argument('--text', type=Path, help='a saved 0.0.4 text scrape')
    ap.add_argument('--contract', type=Path, help="docs/metrics.md: compare its table with CONTRACT")
    ap.add_argument('--no-ledger', action='store_true', help='the node runs without a ledger')
    ap.add_argument('--paper', action='store_true', help="the node runs the paper's error model")
    ap.add_argument('--hardware-id', help='the hardware_id every series must carry')
    ap.add_argument('--allow-missing', action='append', default=[], metavar='NAME',
                    help='a metric that may be absent from this scrape (repeatable)')
    args = ap.parse_args()
    fail = Failures()
    if not (args.url or args.openmetrics or args.text or args.contract):
        ap.error('give --url, --openmetrics F --text F, or --contract')
    if args.url and (args.openmetrics or args.text):
        ap.error('--url or the files, not both')
    if bool(args.openmetrics) != bool(args.text):
        ap.error('--openmetrics and --text go together')

    if args.contract:
        n = check_contract(args.contract, fail)
        if not fail.items:
            print(f'ok: {args.contract} and CONTRACT name the same {n} metrics, types and labels')

    if args.url or args.openmetrics:
        if args.url:
            om_body, om_type = fetch(args.url, OPENMETRICS_ACCEPT)
            text_body, text_type = fetch(args.url, None)
            if not om_type.startswith('application/openmetrics-text'):
                fail(f'asked for OpenMetrics, got Content-Type {om_type!r}')
            if not text_type.startswith('text/plain') or 'version=0.0.4' not in text_type:
                fail(f'no Accept header: Content-Type {text_type!r}, not text/plain; version=0.0.4')
        else:
            om_body, text_body = args.openmetrics.read_text(), args.text.read_text()
        if '# EOF' in text_body.splitlines():
            fail('the 0.0.4 scrape ends with # EOF: it is OpenMetrics')
        scrapes = {}
        for fmt, parse, body in (('openmetrics', parse_openmetrics, om_body),
                                 ('text 0.0.4', parse_text, text_body)):
            try:
                scrapes[fmt] = series_of(list(parse(body)))
            except Exception as e:  # the parsers raise ValueError and others
                fail(f'{fmt}: does not parse: {type(e).__name__}: {e}')
        keys = {fmt: check_scrape(fmt, got, args, fail) for fmt, got in scrapes.items()}
        if len(keys) == 2 and keys['openmetrics'] != keys['text 0.0.4']:
            a, b = keys['openmetrics'], keys['text 0.0.4']
            fail(f'the two formats differ: only in OpenMetrics {sorted(a - b)[:5]}, '
                 f'only in 0.0.4 {sorted(b - a)[:5]}')
        if not fail.items:
            om = scrapes['openmetrics']
            build = om['ins_health_build_info'][1][0].labels
            n_samples = sum(len(s) for _, s in om.values())
            print(f'ok: {len(om)} metrics, {n_samples} samples, the same in OpenMetrics and 0.0.4; '
                  f'hardware_id={build["hardware_id"]} version={build["version"]} '
                  f'error_model={build["error_model"]}'
                  + (' (no ledger)' if args.no_ledger else '') + (' (paper)' if args.paper else ''))

    for f in fail.items:
        print('FAIL ' + f, file=sys.stderr)
    return 1 if fail.items else 0


if __name__ == '__main__':
    sys.exit(main())
