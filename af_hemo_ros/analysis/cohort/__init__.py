"""Virtual cohorts (ROS-free): the population (population.py, data/population.yaml), drawing and
screening patients (make.py), the cohort file (patients.py), the paper's protocol per patient
(paper.py), the resumable journal and tables (store.py), figures (figures.py) and the runner
(run.py). The command is ``af-hemo cohort`` (controllers/cohort.py); docs/cohorts.md.
"""
