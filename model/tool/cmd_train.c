/* cmd_train.c -- reactgan synth and reactgan train (filled in with the data module). */
#include "tool.h"

#include <stdio.h>

int cmd_synth(int argc, char **argv)
{
    (void)argc, (void)argv;
    fprintf(stderr, "reactgan: synth is not built yet\n");
    return 1;
}

int cmd_train(int argc, char **argv)
{
    (void)argc, (void)argv;
    fprintf(stderr, "reactgan: train is not built yet\n");
    return 1;
}
