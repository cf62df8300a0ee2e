"""``pbgrid bench``: every speed claim measured against the alternatives in one run.

`harness` (the one timing loop), `environment` (the machine record), `sample` (the seeded
entry-cost sample), the suites `solver`, `force`, `tables` and `lookups`, `schema` (the
JSON layout and its checker), `report` (Markdown and plots) and `runner` (the command).
"""
