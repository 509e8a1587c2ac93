# Table of contents. Files under book/notebooks/ are the executed notebooks that
# `timid reproduce` writes there (sources in notebooks/).
format: jb-book
root: book/notebooks/intro
parts:
  - caption: Getting started
    chapters:
      - file: book/notebooks/00_walkthrough
  - caption: Pipeline
    chapters:
      - file: book/notebooks/01_dataset
      - file: book/notebooks/02_features
      - file: book/chapters/03_train
        sections:
          - file: book/notebooks/03_train_mutex
          - file: book/notebooks/03_train_ordering
  - caption: Experiments
    chapters:
      - file: book/notebooks/04_sim2real
      - file: book/notebooks/05_ablations
      - file: book/notebooks/06_baselines
      - file: book/notebooks/07_qualitative
      - file: book/notebooks/08_multitask
      - file: book/notebooks/09_signal
  - caption: Results
    chapters:
      - file: book/notebooks/results
  - caption: Performance
    chapters:
      - file: book/performance
      - file: book/cost_model
      - file: book/notebooks/timings
