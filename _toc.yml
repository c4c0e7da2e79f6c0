# Table of contents: only these files are built.
format: jb-book
root: book/index
parts:
  - caption: Foundations
    numbered: true
    chapters:
      - file: book/01_why_escooters
      - file: book/02_kinematics
      - file: book/03_newton_euler
      - file: book/04_constraints
      - file: book/05_baumgarte
  - caption: The scooter
    numbered: true
    chapters:
      - file: book/06_scooter_model
      - file: book/07_initial_conditions
      - file: book/08_simulations
      - file: book/09_stability
      - file: book/10_backends
      - file: book/11_control
  - caption: Course
    chapters:
      - file: book/exercises
  - caption: Appendix
    chapters:
      - file: book/appendix_notation
      - file: book/appendix_parameters
      - file: book/references
