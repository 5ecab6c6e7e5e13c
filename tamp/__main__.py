from tamp.cli import run

run()
