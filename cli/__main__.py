from warpduel.cli.main import run

run()
