from v2f_cli.cli import main

main()
