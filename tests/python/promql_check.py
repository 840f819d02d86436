#!/usr/bin/env python3
"""Check every PromQL expression the repository ships: the Grafana dashboard's and the
alert rules'.

Usage:
  promql_check.py --list [--hardware-id ID]
  promql_check.py --prometheus URL [--time T] [--hardware-id ID] [--no-ledger] [--paper]
  promql_check.py --promtool

--list        prints each expression (dashboard ones with $hardware_id substituted: the
              regex `.*` unless --hardware-id is given) and the queries that check it.
--prometheus  asks the Prometheus at URL (/api/v1/query, at --time T if given) for each
              query and fails, naming the expression, when one errors or returns no
              series. An alert's expression returns nothing while the alert is quiet,
              so its comparisons are sent with `bool` (`A == 1` -> `A == bool 1`: a
              series whenever A has data), and each operand of a top-level
              and/or/unless that reads a metric is queried on its own.
              --no-ledger / --paper allow the expressions that read the ledger's
              (ins_health_unit_* but unit_level) or the coupled model's metrics to be
              empty: the node leaves them out then (docs/metrics.md).
--promtool    runs promtool check config, check rules and test rules on the shipped
              files.

Talks to no host but URL (proxies from the environment are ignored). Needs Python 3
and PyYAML (tests/python/requirements.txt).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
DASHBOARD = ROOT / 'config/grafana/ins_health.json'
RULES = ROOT / 'config/prometheus/ins_health.rules.yml'
PROM_CONFIG = ROOT / 'config/prometheus/prometheus.yml'
RULES_TEST = ROOT / 'config/prometheus/ins_health.rules.test.yml'

# Grafana's built-in interval variables, at values a 15 s scrape supports.
GRAFANA_VARS = {'__rate_interval': '1m', '__interval': '15s', '__range': '1h'}

LEDGER = re.compile(r'\bins_health_unit_(?!level\b)\w+')
COUPLED = re.compile(r'\bins_health_(azimuth_error|aid_latency)\w*')

# --- a small PromQL tokenizer ------------------------------------------------------
#
# Enough of PromQL's lexical structure to find operators at one nesting level: groups
# ((), [], {}) and strings are single tokens, so nothing inside a label matcher, a
# range or a `by (...)` list is ever taken for an operator.

COMPARISONS = {'==', '!=', '>', '<', '>=', '<='}
SET_OPS = {'and', 'or', 'unless'}
# Keywords whose following (...) is a label list, not an expression.
LABEL_LIST_BEFORE = {'by', 'without', 'on', 'ignoring', 'group_left', 'group_right'}
# Aggregations taking one expression (a parameterised one, topk etc., is left whole).
AGGREGATIONS = {'sum', 'min', 'max', 'avg', 'group', 'stddev', 'stdvar', 'count'}
KEYWORDS = SET_OPS | LABEL_LIST_BEFORE | {'bool', 'offset', 'atan2', 'inf', 'nan'}
CLOSING = {'(': ')', '[': ']', '{': '}'}

_OPERATOR = re.compile(r'==|!=|>=|<=|=~|!~|[-+*/%^<>=,@:]')
_IDENT = re.compile(r'[A-Za-z_:][A-Za-z0-9_:]*')
_NUMBER = re.compile(r'0[xX][0-9a-fA-F]+|(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?(?:[smhdwy]|ms)*')


class Token:
    """kind: 'group' (text includes its brackets), 'string', 'ident', 'number', 'op'."""

    def __init__(self, kind: str, text: str, start: int, end: int):
        self.kind, self.text, self.start, self.end = kind, text, start, end

    def inner(self) -> str:
        return self.text[1:-1]

    def __repr__(self) -> str:
        return f'{self.kind}:{self.text}'


def _skip_string(s: str, i: int) -> int:
    """The index after the string literal that starts at s[i]."""
    quote = s[i]
    i += 1
    while i < len(s):
        if s[i] == '\\' and quote != '`':
            i += 2
            continue
        if s[i] == quote:
            return i + 1
        i += 1
    raise ValueError(f'unterminated string in {s!r}')


def tokenize(s: str) -> list[Token]:
    """The tokens of one nesting level of s."""
    out: list[Token] = []
    i = 0
    while i < len(s):
        c = s[i]
        if c.isspace():
            i += 1
        elif c == '#':  # a comment runs to the end of the line
            j = s.find('\n', i)
            i = len(s) if j < 0 else j
        elif c in '"\'`':
            j = _skip_string(s, i)
            out.append(Token('string', s[i:j], i, j))
            i = j
        elif c in CLOSING:
            stack = [CLOSING[c]]
            j = i + 1
            while stack:
                if j >= len(s):
                    raise ValueError(f'unbalanced {c!r} in {s!r}')
                d = s[j]
                if d in '"\'`':
                    j = _skip_string(s, j)
                    continue
                if d in CLOSING:
                    stack.append(CLOSING[d])
                elif d in ')]}':
                    if d != stack.pop():
                        raise ValueError(f'mismatched {d!r} in {s!r}')
                j += 1
            out.append(Token('group', s[i:j], i, j))
            i = j
        elif c in ')]}':
            raise ValueError(f'unbalanced {c!r} in {s!r}')
        elif m := _NUMBER.match(s, i):
            out.append(Token('number', m.group(), i, m.end()))
            i = m.end()
        elif m := _IDENT.match(s, i):
            out.append(Token('ident', m.group(), i, m.end()))
            i = m.end()
        elif m := _OPERATOR.match(s, i):
            out.append(Token('op', m.group(), i, m.end()))
            i = m.end()
        else:
            raise ValueError(f'unexpected {c!r} at {i} in {s!r}')
    return out


def _is_set_op(t: Token) -> bool:
    return t.kind == 'ident' and t.text.lower() in SET_OPS


def _is_comparison(t: Token) -> bool:
    return t.kind == 'op' and t.text in COMPARISONS


def _after_label_list_keyword(toks: list[Token], i: int) -> bool:
    return i > 0 and toks[i - 1].kind == 'ident' and toks[i - 1].text.lower() in LABEL_LIST_BEFORE


def _split_commas(s: str) -> list[tuple[int, int]]:
    """The spans of s's comma-separated parts (commas of this level only)."""
    spans, start = [], 0
    for t in tokenize(s):
        if t.kind == 'op' and t.text == ',':
            spans.append((start, t.start))
            start = t.end
    spans.append((start, len(s)))
    return spans


def with_bool(expr: str) -> str:
    """expr with `bool` after every comparison that lacks it, at every nesting level
    (label lists, matchers, ranges and strings untouched). `bool` goes right after the
    operator, before any on()/ignoring(), as PromQL's grammar has it."""
    toks = tokenize(expr)
    out, last = [], 0
    for i, t in enumerate(toks):
        if t.kind == 'group' and t.text[0] == '(' and not _after_label_list_keyword(toks, i):
            inner = t.inner()
            parts, pos = [], 0
            for a, b in _split_commas(inner):
                parts.append(inner[pos:a])
                parts.append(with_bool(inner[a:b]) if inner[a:b].strip() else inner[a:b])
                pos = b
            parts.append(inner[pos:])
            out.append(expr[last:t.start] + '(' + ''.join(parts) + ')')
            last = t.end
        elif _is_comparison(t):
            nxt = toks[i + 1] if i + 1 < len(toks) else None
            if not (nxt and nxt.kind == 'ident' and nxt.text.lower() == 'bool'):
                out.append(expr[last:t.end] + ' bool')
                last = t.end
    out.append(expr[last:])
    return ''.join(out)


def reads_metric(expr: str) -> bool:
    """Whether expr selects a series (a metric name or a bare {matcher}), at any depth."""
    toks = tokenize(expr)
    for i, t in enumerate(toks):
        nxt = toks[i + 1] if i + 1 < len(toks) else None
        if t.kind == 'group':
            if t.text[0] == '{' and not (i > 0 and toks[i - 1].kind == 'ident'):
                return True
            if t.text[0] == '(' and not _after_label_list_keyword(toks, i) and reads_metric(t.inner()):
                return True
        elif t.kind == 'ident' and t.text.lower() not in KEYWORDS:
            called = nxt is not None and nxt.kind == 'group' and nxt.text[0] == '('
            grouped = nxt is not None and nxt.kind == 'ident' and nxt.text.lower() in ('by', 'without')
            if not called and not grouped:
                return True
    return False


def _strip_matching_modifier(toks: list[Token]) -> list[Token]:
    """An operand after a set operator without the operator's on(...)/ignoring(...)."""
    if len(toks) >= 2 and toks[0].kind == 'ident' and toks[0].text.lower() in ('on', 'ignoring') \
            and toks[1].kind == 'group':
        return toks[2:]
    return toks


def probes(expr: str) -> list[str]:
    """The queries that show expr's inputs have data, whether or not expr is true."""
    expr = expr.strip()
    toks = tokenize(expr)
    if len(toks) == 1 and toks[0].kind == 'group' and toks[0].text[0] == '(':
        return probes(toks[0].inner())
    # The lowest precedence first: or, then and/unless; each operand on its own.
    for ops in ({'or'}, {'and', 'unless'}):
        cuts = [i for i, t in enumerate(toks) if _is_set_op(t) and t.text.lower() in ops]
        if cuts:
            out: list[str] = []
            bounds = [-1] + cuts + [len(toks)]
            for a, b in zip(bounds, bounds[1:]):
                part = _strip_matching_modifier(toks[a + 1:b])
                if not part:
                    raise ValueError(f'empty operand in {expr!r}')
                text = expr[part[0].start:part[-1].end]
                if reads_metric(text):
                    out.extend(probes(text))
            return out
    # `agg [by (...)] (inner) [by (...)]`: probe inner's operands inside the same
    # aggregation, so each query groups as the rule does.
    g = _aggregation_argument(toks)
    if g is not None and len(_split_commas(g.inner())) == 1:
        head, tail = expr[:g.start], expr[g.end:]
        return [f'{head}({p}){tail}' for p in probes(g.inner())]
    return [with_bool(expr)]


def _aggregation_argument(toks: list[Token]) -> Token | None:
    """The argument group when toks are exactly `agg [by|without (..)] (arg) [by|without (..)]`."""
    if not toks or toks[0].kind != 'ident' or toks[0].text.lower() not in AGGREGATIONS:
        return None
    rest = toks[1:]

    def grouping(ts: list[Token]) -> bool:
        return len(ts) >= 2 and ts[0].kind == 'ident' and ts[0].text.lower() in ('by', 'without') \
            and ts[1].kind == 'group' and ts[1].text[0] == '('
    if grouping(rest):
        rest = rest[2:]
    if not rest or rest[0].kind != 'group' or rest[0].text[0] != '(':
        return None
    arg, rest = rest[0], rest[1:]
    if not rest or (grouping(rest) and len(rest) == 2):
        return arg
    return None


# --- the expressions -----------------------------------------------------------------

def substitute(expr: str, hardware_id: str) -> str:
    values = dict(GRAFANA_VARS, hardware_id=hardware_id)

    def one(m: re.Match) -> str:
        name = m.group(1) or m.group(2) or m.group(3)
        if name not in values:
            raise ValueError(f'unknown Grafana variable ${name} in {expr!r}')
        return values[name]
    # $name, ${name}, [[name]]
    return re.sub(r'\$\{(\w+)(?::\w+)?\}|\$(\w+)|\[\[(\w+)\]\]', one, expr)


def dashboard_exprs(hardware_id: str) -> list[tuple[str, str]]:
    """(where, expr) of every panel target, rows' nested panels included."""
    dash = json.loads(DASHBOARD.read_text())
    out = []

    def walk(panels):
        for p in panels:
            for t in p.get('targets', []):
                if t.get('expr'):
                    out.append((f'dashboard "{p.get("title")}" {t.get("refId")}',
                                substitute(t['expr'], hardware_id)))
            walk(p.get('panels', []))
    walk(dash.get('panels', []))
    return out


def rule_exprs() -> list[tuple[str, str]]:
    doc = yaml.safe_load(RULES.read_text())
    out = []
    for group in doc['groups']:
        for rule in group['rules']:
            kind = 'alert' if 'alert' in rule else 'record'
            out.append((f'{kind} {rule.get(kind)}', ' '.join(rule['expr'].split())))
    return out


def all_exprs(hardware_id: str) -> list[tuple[str, str]]:
    return dashboard_exprs(hardware_id) + rule_exprs()


# --- modes ---------------------------------------------------------------------------

def query(opener, base: str, q: str, at: str | None) -> tuple[str, int]:
    """('', series count) or (error message, 0)."""
    params = {'query': q}
    if at:
        params['time'] = at
    url = base.rstrip('/') + '/api/v1/query?' + urllib.parse.urlencode(params)
    try:
        with opener.open(url, timeout=30) as r:
            body = json.load(r)
    except urllib.error.HTTPError as e:
        try:
            body = json.load(e)
        except ValueError:
            return f'HTTP {e.code}', 0
    except (urllib.error.URLError, OSError, ValueError) as e:
        return f'request failed: {e}', 0
    if body.get('status') != 'success':
        return f'{body.get("errorType")}: {body.get("error")}', 0
    data = body['data']
    if data['resultType'] in ('vector', 'matrix'):
        return '', len(data['result'])
    return '', 1  # a scalar or a string always has a value


def check_prometheus(args) -> int:
    parsed = urllib.parse.urlsplit(args.prometheus)
    if parsed.scheme not in ('http', 'https') or not parsed.netloc:
        print(f'--prometheus wants http://host:port, not {args.prometheus!r}', file=sys.stderr)
        return 2
    # No proxy: the only host asked is the one given.
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    failed = []
    exprs = all_exprs(args.hardware_id)
    for where, expr in exprs:
        optional = (args.no_ledger and LEDGER.search(expr)) or (args.paper and COUPLED.search(expr))
        print(f'{where}: {expr}')
        for q in probes(expr):
            err, n = query(opener, args.prometheus, q, args.time)
            if err:
                verdict = f'ERROR {err}'
                failed.append((where, q, err))
            elif n == 0 and not optional:
                verdict = 'NO DATA'
                failed.append((where, q, 'no data'))
            else:
                verdict = f'{n} series' + (' (may be empty)' if optional and n == 0 else '')
            print(f'  -> {q}\n     {verdict}')
    if failed:
        print(f'\n{len(failed)} of the queries of {len(exprs)} expressions failed:', file=sys.stderr)
        for where, q, why in failed:
            print(f'  {where}: {why}: {q}', file=sys.stderr)
        return 1
    print(f'\nok: {len(exprs)} expressions have data at {args.prometheus}')
    return 0


def check_promtool() -> int:
    promtool = shutil.which('promtool')
    if not promtool:
        print('promtool not found (Debian: apt-get install prometheus)', file=sys.stderr)
        return 1
    status = 0
    for cmd in (['check', 'config', PROM_CONFIG], ['check', 'rules', RULES], ['test', 'rules', RULES_TEST]):
        argv = [promtool] + [str(c.relative_to(ROOT)) if isinstance(c, Path) else c for c in cmd]
        print('$ promtool ' + ' '.join(argv[1:]), flush=True)
        r = subprocess.run(argv, cwd=ROOT)
        if r.returncode:
            print(f'FAILED: promtool {" ".join(argv[1:])}', file=sys.stderr)
            status = 1
    return status


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--list', action='store_true', help='print every expression and its probes')
    ap.add_argument('--prometheus', metavar='URL', help='query this Prometheus for each expression')
    ap.add_argument('--time', metavar='T', help='evaluation time (RFC 3339 or Unix seconds)')
    ap.add_argument('--hardware-id', default='.*', help='the value of $hardware_id (a regex; default .*)')
    ap.add_argument('--no-ledger', action='store_true', help='ledger expressions may be empty')
    ap.add_argument('--paper', action='store_true', help='coupled-model expressions may be empty')
    ap.add_argument('--promtool', action='store_true', help='promtool check/test the shipped files')
    args = ap.parse_args()
    if not (args.list or args.prometheus or args.promtool):
        ap.error('give --list, --prometheus URL or --promtool')
    status = 0
    if args.list:
        exprs = all_exprs(args.hardware_id)
        for where, expr in exprs:
            print(f'{where}: {expr}')
            for q in probes(expr):
                if q != expr:
                    print(f'  -> {q}')
        print(f'{len(exprs)} expressions')
    if args.promtool:
        status |= check_promtool()
    if args.prometheus:
        status |= check_prometheus(args)
    return status


if __name__ == '__main__':
    sys.exit(main())
