"""``python -m parabot_model.sizing --out docs/sizing``: write the sizing report."""

import argparse
import sys

from ..description import ConfigError


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m parabot_model.sizing',
                                     description='Sizing report (thesis chapter 4).')
    parser.add_argument('--out', default='docs/sizing', help='output folder (Markdown + PNG)')
    parser.add_argument('--config', default=None, help='robot YAML (default config/parabot.yaml)')
    parser.add_argument('--budget', type=int, default=None,
                        help='optimiser evaluations (default sizing.optimisation.max_evaluations)')
    parser.add_argument('--no-optimise', action='store_true', help='skip the optimisation')
    args = parser.parse_args(argv)
    if args.budget is not None and args.budget < 1:
        print(f'error: --budget must be >= 1, got {args.budget}', file=sys.stderr)
        return 2
    from .report import build_report
    try:
        build_report(args.out, args.config, args.budget, not args.no_optimise)
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
