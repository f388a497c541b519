from v2f_cli.cli import main

if __name__ == "__main__":  # a spawned worker process imports this module too
    main()
