"""Print the hostile tiers' case counts: the generated tier per command and per value
class, the crafted files per format, (the seeded tier, tests/test_hostile.py, counts its own).

    ./run.sh python -m tests.hostile.census
"""
from __future__ import annotations


def main() -> None:
    from tests.hostile.crafted import crafted_cases
    from tests.hostile.generate import VALUE_CLASSES, all_cases, census, generated_cases

    cases = generated_cases()
    full = all_cases()
    by_cmd, by_cls = census(cases)
    print(f'generated tier: {len(cases)} distinct cases of {len(full)} = '
          f'{len(full) // len(VALUE_CLASSES)} argument slots (each wind profile counted '
          f'apart) x {len(VALUE_CLASSES)} value classes')
    print('| command | cases |\n| --- | ---: |')
    for k, v in by_cmd.items():
        print(f'| {k} | {v} |')
    print('\n| value class | cases |\n| --- | ---: |')
    for k, v in by_cls.items():
        print(f'| {k} | {v} |')
    crafted = crafted_cases()
    fmts: dict[str, int] = {}
    for c in crafted:
        fmts[c[1]] = fmts.get(c[1], 0) + 1
    print(f'\ncrafted files: {len(crafted)} cases ' + ', '.join(f'{k} {v}' for k, v in
                                                              fmts.items())
          + '; plus 16 damaged sweep cache chunks (tests/test_hostile_files.py)')
    print(f'total generated and crafted: {len(cases) + len(crafted) + 16} (the seeded tier, '
          'tests/test_hostile.py, adds its own)')


if __name__ == '__main__':
    main()
