"""Layer 6, ``evaluation``: measuring flights — the metrics of one (``metrics``),
campaigns over random cases, disturbance levels and folders of worlds (``compare``,
``sweep``, ``worldset``), the contact cases (``contacts``), the controller matrix
(``matrix``) and the reports (``report``).

May import: every layer below (``util`` .. ``render``). Never the command line.
"""
