from v2f_cli.cli import main

if __name__ == "__main__":  # only when run, not when imported
    main()
