"""
Sizing of the arm (thesis chapter 4).

Sections, strength, buckling, deflection, motors, design optimisation and the report
(``python -m parabot_model.sizing --out docs/sizing``).
"""
